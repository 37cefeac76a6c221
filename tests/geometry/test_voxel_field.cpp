// Distance fields of octomaps built from their voxels (distance transforms):
// every node against the voxel set's exact signed distance, by brute force
// over the occupied cubes outside and by the octree's own (exact) query
// everywhere.
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/octree_obstacle.h"
#include "octree_test_util.h"
#include "test_util.h"
#include "voxel_field.h"

namespace cannula::geometry {
namespace {

constexpr double kRes = 0.1;
constexpr unsigned kOrigin = 32768;  // OctoMap's key of the cell at coordinate 0

double boxDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  return (lo - p).cwiseMax(p - hi).cwiseMax(0.0).norm();
}

// A map of finest cells occupied at random (some marked free) with a solid
// 4x4x4 block (pruned by OctoMap into one leaf two levels up) and a few
// cells at negative keys; the occupied cubes in map coordinates.
class VoxelFieldTest : public ::testing::Test {
 protected:
  void SetUp() override {
    octomap::OcTree tree(kRes);
    std::mt19937_64 rng(7);
    std::bernoulli_distribution occupied(0.25);
    auto mark = [&](int x, int y, int z, bool occ) {
      tree.updateNode(octomap::OcTreeKey(static_cast<octomap::key_type>(kOrigin + x),
                                         static_cast<octomap::key_type>(kOrigin + y),
                                         static_cast<octomap::key_type>(kOrigin + z)),
                      occ);
      if (occ) cubes_.push_back(Eigen::Vector3d(x, y, z) * kRes);
    };
    for (int z = -3; z < 9; ++z)
      for (int y = -2; y < 10; ++y)
        for (int x = -4; x < 8; ++x) {
          if (x >= 4 && x < 8 && y >= 4 && y < 8 && z >= 4 && z < 8) {
            mark(x, y, z, true);
            continue;
          }
          const bool occ = occupied(rng);
          if (occ || x % 3 == 0) mark(x, y, z, occ);  // the others stay unknown
        }
    tree.updateInnerOccupancy();
    tree.prune();
    path_ = dir_.file("map.bt");
    ASSERT_TRUE(tree.writeBinary(path_));
  }

  // Outside the cubes: the distance to the nearest one (map units).
  double outside(const Eigen::Vector3d& p_M) const {
    double best = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& lo : cubes_)
      best = std::min(best, boxDistance(p_M, lo, lo + Eigen::Vector3d::Constant(kRes)));
    return best;
  }

  // Every node of a field of the map under X (a translation and uniform
  // scale s) against the exact distances; returns how many were inside.
  int checkEveryNode(const Eigen::Matrix4d& X, double cell, double margin) {
    const auto map = std::dynamic_pointer_cast<const OctreeObstacle>(
        loadObstacle(test::octomapSpec(path_, 1.0, X)));
    const double s = X(0, 0);
    DistanceFieldOptions o;
    o.cell = cell;
    o.margin = margin;
    DistanceFieldInfo info;
    const auto field = DistanceField::build(*map, o, &info);
    EXPECT_EQ(info.method, FieldMethod::kVoxels);
    EXPECT_LE(field->cell(), cell * (1 + 1e-6));
    // The grid covers the occupied cells plus the margin.
    const Aabb b = map->bounds();
    for (int a = 0; a < 3; ++a) {
      EXPECT_LE(field->origin()[a], b.min[a] - margin + 1e-9);
      EXPECT_GE(field->origin()[a] + field->cell() * (field->nodes()[a] - 1),
                b.max[a] + margin - 1e-9);
    }
    int inside = 0;
    const double tolerance = 1e-5 * s;  // float values
    for (int k = 0; k < field->nodes()[2]; ++k)
      for (int j = 0; j < field->nodes()[1]; ++j)
        for (int i = 0; i < field->nodes()[0]; ++i) {
          const Eigen::Vector3d p = field->origin() + field->cell() * Eigen::Vector3d(i, j, k);
          const double value = field->node(i, j, k);
          const double exact = map->signedDistance(p);
          EXPECT_NEAR(value, exact, tolerance) << i << " " << j << " " << k;
          const Eigen::Vector3d p_M = (p - X.topRightCorner<3, 1>()) / s;
          if (exact > 0.0) {
            EXPECT_NEAR(value, s * outside(p_M), tolerance) << i << " " << j << " " << k;
          } else if (exact < 0.0) {
            ++inside;
          }
        }
    return inside;
  }

  test::TempDir dir_;
  std::string path_;
  std::vector<Eigen::Vector3d> cubes_;  // lowest corners, map frame
};

TEST_F(VoxelFieldTest, EveryNodeIsExactAtTheMapsResolution) {
  EXPECT_GT(checkEveryNode(Eigen::Matrix4d::Identity(), kRes, 0.25), 10);
}

TEST_F(VoxelFieldTest, EveryNodeIsExactOnARefinedLattice) {
  // A cell asked for of 0.04 refines each voxel 3 times (0.0333).
  EXPECT_GT(checkEveryNode(Eigen::Matrix4d::Identity(), 0.04, 0.1), 100);
}

TEST_F(VoxelFieldTest, EveryNodeIsExactOnACoarserGridOfLatticePoints) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X.topLeftCorner<3, 3>() *= 2.5;
  X.topRightCorner<3, 1>() = Eigen::Vector3d(1.25, -3.0, 0.5);
  // The scaled lattice cell is 0.25: a cell of 0.6 asked for keeps every
  // second lattice point (0.5).
  checkEveryNode(X, 0.6, 0.7);
}

TEST_F(VoxelFieldTest, RotatedMapsAreSampled) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const auto map = std::dynamic_pointer_cast<const OctreeObstacle>(
      loadObstacle(test::octomapSpec(path_, 1.0, X)));
  EXPECT_FALSE(map->alignedWithScene());
  EXPECT_FALSE(map->alignedLattice().has_value());
  DistanceFieldOptions o;
  o.cell = kRes;
  o.margin = 0.2;
  DistanceFieldInfo info;
  DistanceField::build(*map, o, &info);
  EXPECT_EQ(info.method, FieldMethod::kSampled);
}

TEST_F(VoxelFieldTest, TooManyNodesFallBackToSampling) {
  const auto map = loadObstacle(test::octomapSpec(path_));
  DistanceFieldOptions o;
  o.cell = kRes;
  o.margin = 0.2;
  o.max_nodes = 1000;  // the aligned grid needs about 6000
  DistanceFieldInfo info;
  const auto field = DistanceField::build(*map, o, &info);
  EXPECT_EQ(info.method, FieldMethod::kSampled);
  EXPECT_LE(std::size_t(field->nodes()[0]) * field->nodes()[1] * field->nodes()[2], o.max_nodes);
}

TEST(SquaredDistanceTransform, MatchesBruteForce) {
  const std::array<int, 3> n{7, 5, 9};
  std::mt19937_64 rng(3);
  std::bernoulli_distribution feature(0.05);
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> f(7 * 5 * 9);
  std::vector<Eigen::Vector3d> features;
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) {
        const bool on = feature(rng);
        f[static_cast<std::size_t>((k * n[1] + j) * n[0] + i)] = on ? 0.0 : inf;
        if (on) features.emplace_back(i, j, k);
      }
  ASSERT_GT(features.size(), 3u);
  detail::squaredDistanceTransform(f, n, 2);
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) {
        double best = inf;
        for (const Eigen::Vector3d& q : features)
          best = std::min(best, (q - Eigen::Vector3d(i, j, k)).squaredNorm());
        EXPECT_EQ(f[static_cast<std::size_t>((k * n[1] + j) * n[0] + i)], best);
      }
  // No feature at all: infinity everywhere.
  std::vector<double> none(f.size(), inf);
  detail::squaredDistanceTransform(none, n, 1);
  for (double v : none) EXPECT_EQ(v, inf);
}

}  // namespace
}  // namespace cannula::geometry
