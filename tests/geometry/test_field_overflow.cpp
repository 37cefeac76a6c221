// Distance fields on extreme input: grids whose node counts would overflow
// int, points that are not finite, and obstacles whose surface is so large
// that sampling every node near it would take minutes (the sampled build's
// budget, counted in queries, never in seconds).
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <atomic>
#include <cfloat>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <stdexcept>

#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/octree_obstacle.h"
#include "cannula/geometry/sphere.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

// An obstacle that counts its distance queries (from any thread).
class Counting final : public Obstacle {
 public:
  explicit Counting(std::shared_ptr<const Obstacle> inner) : inner_(std::move(inner)) {}
  double signedDistance(const Eigen::Vector3d& p) const override {
    calls.fetch_add(1, std::memory_order_relaxed);
    return inner_->signedDistance(p);
  }
  Aabb bounds() const override { return inner_->bounds(); }
  geometry::ObstacleKind kind() const override { return inner_->kind(); }
  mutable std::atomic<long> calls{0};

 private:
  std::shared_ptr<const Obstacle> inner_;
};

// The solid axis-aligned box [lo, hi]: the exact signed distance, cheap
// enough that a test can afford the millions of queries an unbounded build
// of a large one made.
class SolidBox final : public Obstacle {
 public:
  SolidBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) : lo_(lo), hi_(hi) {}
  double signedDistance(const Eigen::Vector3d& p) const override {
    const Eigen::Vector3d q = (p - 0.5 * (lo_ + hi_)).cwiseAbs() - 0.5 * (hi_ - lo_);
    return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
  }
  Aabb bounds() const override { return {lo_, hi_}; }
  geometry::ObstacleKind kind() const override { return geometry::ObstacleKind::kOther; }

 private:
  Eigen::Vector3d lo_, hi_;
};

std::size_t nodeCount(const DistanceField& f) {
  return std::size_t(f.nodes()[0]) * f.nodes()[1] * f.nodes()[2];
}

// What a sampled build may ask at most: the budget, plus the corners and
// centres of every try's 8^3-cell blocks (the first, finest try has the most
// nodes; later ones at least 1.1^3 times fewer each).
double queryBound(const DistanceFieldOptions& o) {
  return double(o.max_samples) + 2.0 * double(o.max_nodes) / 512.0 * 4.0 + 1000.0;
}

TEST(FieldOverflow, HugeExtentsGiveAGridWithinItsLimits) {
  // 2e12 units at a 1e-3 cell: 2e15 nodes per axis, far beyond int.
  const MeshObstacle box(
      test::boxMesh(Eigen::Vector3d::Constant(-1e12), Eigen::Vector3d::Constant(1e12)));
  DistanceFieldOptions o;
  o.cell = 1e-3;
  o.margin = 1.0;
  o.max_nodes = 4096;
  const auto field = DistanceField::build(box, o);
  for (int a = 0; a < 3; ++a) {
    EXPECT_GE(field->nodes()[a], 2);
    EXPECT_LE(field->nodes()[a], 4096);
  }
  EXPECT_LE(nodeCount(*field), o.max_nodes);
  EXPECT_TRUE(std::isfinite(field->cell()));
  // The box's own field is exact at its nodes (its distance is a plane's).
  EXPECT_NEAR(field->signedDistance(field->origin()), std::sqrt(3.0), 1e-2);
  // A cell wider than the whole box keeps the nodes on the box.
  o.cell = 1e300;
  o.max_nodes = std::size_t{1} << 25;
  const MeshObstacle unit(test::boxMesh(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()));
  const auto wide = DistanceField::build(unit, o);
  EXPECT_LE(wide->cell(), 3.0 + 1e-12);
  EXPECT_LT((wide->origin() + wide->cell() * Eigen::Vector3d(wide->nodes()[0] - 1, 0, 0)).norm(),
            10.0);
  EXPECT_TRUE(std::isfinite(wide->signedDistance(Eigen::Vector3d(0.5, 0.5, 0.5))));
}

TEST(FieldOverflow, BoundsBeyondWhatAFloatHoldsAreRefused) {
  const SolidBox vast(Eigen::Vector3d::Constant(-FLT_MAX), Eigen::Vector3d::Constant(FLT_MAX));
  EXPECT_THROW(DistanceField::build(vast, DistanceFieldOptions()), std::invalid_argument);
  const double inf = std::numeric_limits<double>::infinity();
  const SolidBox endless(Eigen::Vector3d(-inf, 0, 0), Eigen::Vector3d(1, 1, 1));
  EXPECT_THROW(DistanceField::build(endless, DistanceFieldOptions()), std::invalid_argument);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const SolidBox undefined(Eigen::Vector3d(nan, 0, 0), Eigen::Vector3d(1, 1, 1));
  EXPECT_THROW(DistanceField::build(undefined, DistanceFieldOptions()), std::invalid_argument);
}

TEST(FieldOverflow, PointsThatAreNotFiniteGiveNaNNotANode) {
  const Sphere ball(Eigen::Vector3d::Zero(), 1.0);
  DistanceFieldOptions o;
  o.cell = 0.1;
  o.margin = 0.5;
  const auto field = DistanceField::build(ball, o);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(nan, 0, 0), Eigen::Vector3d(0, inf, 0),
                                   Eigen::Vector3d(0, 0, -inf), Eigen::Vector3d(nan, nan, nan)}) {
    EXPECT_TRUE(std::isnan(field->signedDistance(p))) << p.transpose();
    const DistanceResult r = field->distance(p);
    EXPECT_TRUE(std::isnan(r.distance));
    EXPECT_FALSE(r.gradient_W.allFinite());
  }
  // Far but finite: clamped into the grid, the value grows with the way out.
  EXPECT_GT(field->signedDistance(Eigen::Vector3d(1e300, 0, 0)), 1e299);
  EXPECT_GT(field->signedDistance(Eigen::Vector3d(-1e30, 1e30, 0)), 1e30);
}

TEST(FieldOverflow, SampledBuildOfAVastSurfaceStaysWithinItsQueryBudget) {
  // A solid 1000-unit cube at a requested 1-unit cell: the grid is coarsened
  // to 2^25 nodes (322 a side); sampling every node near its six faces took
  // 8.7 million queries (minutes for an octree). The build stays within its
  // budget and is still exact far from the faces and close near them.
  auto box = std::make_shared<SolidBox>(Eigen::Vector3d::Constant(-500.0),
                                        Eigen::Vector3d::Constant(500.0));
  const Counting counted(box);
  DistanceFieldOptions o;
  o.cell = 1.0;
  o.margin = 10.0;
  DistanceFieldInfo info;
  const auto field = DistanceField::build(counted, o, &info);
  EXPECT_EQ(info.method, FieldMethod::kSampled);
  EXPECT_EQ(static_cast<long>(info.samples), counted.calls.load());
  EXPECT_LE(double(counted.calls.load()), queryBound(o));
  EXPECT_LE(nodeCount(*field), o.max_nodes);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-510.0, 510.0);
  double worst = 0.0;
  for (int n = 0; n < 2000; ++n) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    worst = std::max(worst, std::abs(field->signedDistance(p) - box->signedDistance(p)));
  }
  EXPECT_LT(worst, field->cell()) << "cell " << field->cell();
  // A smaller budget is kept too, whatever the grid.
  o.max_samples = 50000;
  const Counting recounted(box);
  DistanceField::build(recounted, o, &info);
  EXPECT_LE(double(recounted.calls.load()), queryBound(o));
}

TEST(FieldOverflow, DenseOctomapBuildsItsFieldWithinTheBudget) {
  // Every leaf of a 60^3-voxel box occupied (1 cm voxels, a 0.6 m cube),
  // read as a scene in mm would: the default grid of a 1 mm cell and 10 mm
  // margin is coarsened to 2^25 nodes, and before the budget the build
  // queried the octree about 8 million times.
  test::TempDir dir;
  octomap::OcTree tree(0.01);
  for (int x = 0; x < 60; ++x)
    for (int y = 0; y < 60; ++y)
      for (int z = 0; z < 60; ++z)
        tree.updateNode(
            octomap::point3d(-0.297f + 0.01f * x, -0.297f + 0.01f * y, -0.297f + 0.01f * z), true,
            true);
  tree.updateInnerOccupancy();
  tree.prune();
  ASSERT_TRUE(tree.writeBinary(dir.file("dense.bt")));
  ObstacleSpec spec;
  spec.kind = geometry::ObstacleKind::kOctomap;
  spec.source = geometry::FileSource{};
  spec.name = "dense";
  spec.scene_file = "scene.json";
  spec.key = "obstacles[0]";
  spec.file()->path = dir.file("dense.bt");
  spec.file()->path_as_written = "dense.bt";
  spec.file()->scale = 1000.0;  // m in a scene in mm
  auto map = std::make_shared<OctreeObstacle>(spec);
  const Counting counted(map);
  DistanceFieldOptions o;
  o.cell = 1.0;
  o.margin = 10.0;
  DistanceFieldInfo info;
  const auto field = DistanceField::build(counted, o, &info);
  EXPECT_LE(double(counted.calls.load()), queryBound(o));
  // Deep inside and well outside the field agrees with the map to a cell.
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(100, -50, 20),
                                   Eigen::Vector3d(305, 0, 0), Eigen::Vector3d(0, -308, 290)})
    EXPECT_NEAR(field->signedDistance(p), map->signedDistance(p), field->cell()) << p.transpose();
}

}  // namespace
}  // namespace cannula::geometry
