// DistanceRequest / DistanceResult (issue 11, item 4): for every obstacle
// type, a bounded query answers exactly what an unbounded one does wherever
// the distance is at most the bound, and a value in [bound, distance] (so
// with the right sign) beyond it; primitive ids name a triangle at the
// distance reported; gradients agree with finite differences of
// signedDistance().
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/octree_obstacle.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/tetmesh_file.h"
#include "geometry/mesh_sign_test_util.h"
#include "geometry/mesh_test_util.h"
#include "octree_test_util.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kInf = std::numeric_limits<double>::infinity();

// Random points, half in the obstacle's box, half in it grown by `margin`
// on every side: many inside the obstacle, many near it, some far.
std::vector<Vec3> pointsAround(const Obstacle& o, double margin, int n, unsigned seed) {
  const Aabb box = o.bounds();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Vec3> points;
  for (int i = 0; i < n; ++i) {
    Vec3 p;
    const double grow = i % 2 == 0 ? 0.0 : margin;
    for (int a = 0; a < 3; ++a)
      p[a] = box.min[a] - grow + u(rng) * (box.max[a] - box.min[a] + 2 * grow);
    points.push_back(p);
  }
  return points;
}

struct BoundStats {
  int inside = 0;  // points with a negative distance
  int beyond = 0;  // queries whose distance exceeded the bound
  int cut = 0;     // of those, answered with less than the distance
  int pruned = 0;  // of those, answered without a primitive or nearest point
};

// The contract of DistanceRequest::upper_bound, for the distance alone and
// with nearest point and gradient, against the unbounded answers.
void checkBoundsInto(const Obstacle& o, const std::vector<Vec3>& points,
                     const std::vector<double>& bounds, BoundStats& stats) {
  for (const Vec3& p : points) {
    const double exact = o.signedDistance(p);
    const DistanceResult full = o.distance(p);
    EXPECT_EQ(o.distance(p, DistanceRequest{}).distance, exact);  // unbounded
    if (exact < 0) ++stats.inside;
    for (double bound : bounds) {
      for (bool details : {false, true}) {
        DistanceRequest request;
        request.nearest_point = request.gradient = details;
        request.upper_bound = bound;
        const DistanceResult r = o.distance(p, request);
        if (exact <= bound) {
          ASSERT_EQ(r.distance, exact) << p.transpose() << " bound " << bound;
          if (details) {
            EXPECT_EQ(r.has_nearest, full.has_nearest);
            EXPECT_EQ(r.has_gradient, full.has_gradient);
            EXPECT_EQ(r.primitive_id, full.primitive_id);
            if (r.has_nearest) {
              EXPECT_EQ(r.nearest_W, full.nearest_W);
            }
            if (r.has_gradient) {
              EXPECT_EQ(r.gradient_W, full.gradient_W);
            }
          }
        } else {
          ++stats.beyond;
          ASSERT_GE(r.distance, bound) << p.transpose() << " exact " << exact;
          ASSERT_LE(r.distance, exact) << p.transpose() << " bound " << bound;
          if (r.distance < exact) ++stats.cut;
          if (details && !r.has_nearest && r.primitive_id < 0) ++stats.pruned;
        }
        if (exact < 0) {
          EXPECT_LT(r.distance, 0.0) << p.transpose();
        }
        if (exact > 0) {  // >= the bound when cut off: positive if it is
          EXPECT_GE(r.distance, 0.0) << p.transpose();
          if (bound > 0) {
            EXPECT_GT(r.distance, 0.0) << p.transpose();
          }
        }
      }
    }
  }
}

BoundStats checkBounds(const Obstacle& o, const std::vector<Vec3>& points,
                       const std::vector<double>& bounds) {
  BoundStats stats;
  checkBoundsInto(o, points, bounds, stats);
  return stats;
}

// Relative to a scale s: 0, small, middling, large, none.
std::vector<double> boundsFor(double s) { return {0.0, 0.01 * s, 0.1 * s, 0.5 * s, 2 * s, kInf}; }

// The result's gradient against central differences of signedDistance (step
// h) at points at least `away` from the boundary; returns how many agreed
// within `tolerance` (kinks of the distance, e.g. medial axes, disagree).
int gradientAgreements(const Obstacle& o, const std::vector<Vec3>& points, double h, double away,
                       double tolerance, int* checked) {
  int agree = 0;
  *checked = 0;
  for (const Vec3& p : points) {
    DistanceRequest request;
    request.gradient = true;
    const DistanceResult r = o.distance(p, request);
    EXPECT_TRUE(r.has_gradient) << o.type();
    if (!r.has_gradient || std::abs(r.distance) < away) continue;
    Vec3 fd;
    for (int a = 0; a < 3; ++a) {
      Vec3 hi = p, lo = p;
      hi[a] += h;
      lo[a] -= h;
      fd[a] = (o.signedDistance(hi) - o.signedDistance(lo)) / (2 * h);
    }
    ++*checked;
    if ((fd - r.gradient_W).norm() <= tolerance) ++agree;
  }
  return agree;
}

TEST(DistanceRequest, DefaultsAskForTheExactDistanceAlone) {
  const DistanceRequest request;
  EXPECT_FALSE(request.nearest_point);
  EXPECT_FALSE(request.gradient);
  EXPECT_EQ(request.upper_bound, kInf);
  const DistanceResult result;
  EXPECT_FALSE(result.has_nearest);
  EXPECT_FALSE(result.has_gradient);
  EXPECT_EQ(result.primitive_id, -1);
}

TEST(DistanceRequest, SphereBoundsAndGradient) {
  const Sphere sphere(Vec3(0.5, -1, 2), 1.5);
  const auto points = pointsAround(sphere, 3.0, 400, 1);
  const BoundStats stats = checkBounds(sphere, points, boundsFor(1.0));
  EXPECT_GT(stats.inside, 20);
  EXPECT_GT(stats.beyond, 100);
  for (const Vec3& p : points) {
    const DistanceResult r = sphere.distance(p, DistanceRequest::full());
    EXPECT_EQ(r.primitive_id, 0);
    EXPECT_NEAR(r.distance, (p - sphere.center()).norm() - sphere.radius(), 1e-12);
  }
  int checked = 0;
  EXPECT_EQ(gradientAgreements(sphere, points, 1e-6, 1e-3, 1e-6, &checked), checked);
}

// An analytic reference: the box mesh's distance is the box's.
TEST(DistanceRequest, BoxMeshMatchesAnalyticDistanceUnderBounds) {
  const Vec3 lo(-1, -2, -0.5), hi(2, 1, 0.5);
  const MeshObstacle mesh(test::boxMesh(lo, hi));
  const auto points = pointsAround(mesh, 4.0, 600, 2);
  const BoundStats stats = checkBounds(mesh, points, boundsFor(1.0));
  EXPECT_GT(stats.inside, 30);
  // The bound does stop searches (outside the box the answer is the box
  // distance, here exact, so it is the missing triangle that says so).
  EXPECT_GT(stats.pruned, 100);
  for (const Vec3& p : points) {
    const double reference = test::boxSignedDistance(p, lo, hi);
    for (double bound : boundsFor(1.0)) {
      const DistanceResult r = mesh.distance(p, DistanceRequest::bounded(bound));
      if (reference <= bound - 1e-12) {
        EXPECT_NEAR(r.distance, reference, 1e-12) << p.transpose();
      } else if (reference > bound + 1e-12) {
        EXPECT_GE(r.distance, bound);
        EXPECT_LE(r.distance, reference + 1e-12);
      }
    }
  }
  int checked = 0;
  const int agree = gradientAgreements(mesh, points, 1e-6, 1e-3, 1e-5, &checked);
  EXPECT_GT(checked, 500);
  // Inside, the box's distance has kinks on its medial planes: nearly every
  // point agrees all the same.
  EXPECT_GE(agree, checked * 97 / 100);
}

// Closed (pseudonormals), open (winding number, holes capped), a surface
// (unsigned) and two nested shells: bounds exact below, lower bounds beyond,
// and the primitive names a triangle at the distance reported.
TEST(DistanceRequest, MeshKindsBoundsAndPrimitiveIds) {
  std::vector<std::pair<std::string, std::unique_ptr<MeshObstacle>>> meshes;
  meshes.emplace_back("closed", std::make_unique<MeshObstacle>(test::icosphere(3, 2.0)));
  meshes.emplace_back(
      "open", std::make_unique<MeshObstacle>(test::holedSphere(3, 2.0, Vec3(0.3, 0, 0), 1.2)));
  MeshObstacleOptions surface;
  surface.surface = true;
  meshes.emplace_back("surface", std::make_unique<MeshObstacle>(test::icosphere(2, 2.0), surface));
  TriangleMesh nested = test::icosphere(2, 3.0);
  const TriangleMesh inner = test::icosphere(2, 1.0, Vec3(0.2, 0.1, 0));
  const int offset = static_cast<int>(nested.vertices.size());
  nested.vertices.insert(nested.vertices.end(), inner.vertices.begin(), inner.vertices.end());
  for (auto t : inner.triangles)
    nested.triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
  meshes.emplace_back("nested", std::make_unique<MeshObstacle>(nested));
  meshes.emplace_back("flipped",
                      std::make_unique<MeshObstacle>(test::flipped(test::icosphere(3, 2.0), 3)));
  for (const auto& [name, mesh] : meshes) {
    SCOPED_TRACE(name);
    const auto points = pointsAround(*mesh, 3.0, 500, 3);
    const BoundStats stats = checkBounds(*mesh, points, boundsFor(1.0));
    if (mesh->sign() != MeshSign::kUnsigned) {
      EXPECT_GT(stats.inside, 20);
    }
    EXPECT_GT(stats.cut, 50);
    const TriangleMesh boundary = *mesh->boundaryMesh();
    for (const Vec3& p : points) {
      const DistanceResult r = mesh->distance(p, DistanceRequest::full());
      ASSERT_GE(r.primitive_id, 0);
      ASSERT_LT(r.primitive_id, static_cast<int>(boundary.triangles.size()));
      EXPECT_NEAR(mesh->signedDistanceToTriangle(p, static_cast<std::size_t>(r.primitive_id)),
                  r.distance, 1e-12);
      EXPECT_NEAR(std::abs(r.distance), test::bruteDistance(boundary, p), 1e-9);
      // Under a bound that holds the distance, the same triangle.
      const DistanceResult b =
          mesh->distance(p, DistanceRequest::bounded(std::abs(r.distance) + 0.1));
      EXPECT_EQ(b.primitive_id, r.primitive_id);
      // Beyond it, no triangle is claimed unless the search found one.
      if (r.distance > 0.5) {
        const DistanceResult c = mesh->distance(p, DistanceRequest::bounded(0.25));
        if (c.distance < r.distance) {
          EXPECT_EQ(c.primitive_id, -1);
        }
      }
    }
    int checked = 0;
    const int agree = gradientAgreements(*mesh, points, 1e-6, 1e-3, 1e-5, &checked);
    EXPECT_GE(agree, checked * 95 / 100);
  }
}

TEST(DistanceRequest, TetMeshBoundaryWithCavity) {
  // A 3 x 3 x 3 block of cubes without its centre cube: the boundary's inner
  // shell faces the cavity, which is outside.
  std::vector<Eigen::Vector3i> cells;
  for (int x = 0; x < 3; ++x)
    for (int y = 0; y < 3; ++y)
      for (int z = 0; z < 3; ++z)
        if (!(x == 1 && y == 1 && z == 1)) cells.emplace_back(x, y, z);
  const MeshObstacle tet(tetMeshBoundary(test::cubeCellsTetrahedra(cells, 1.0)),
                         MeshObstacleOptions{ObstacleKind::kTetMesh, false});
  ASSERT_TRUE(tet.closed());
  auto points = pointsAround(tet, 2.0, 500, 4);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(1.05, 1.95);
  for (int i = 0; i < 100; ++i) points.emplace_back(u(rng), u(rng), u(rng));  // in the cavity
  const BoundStats stats = checkBounds(tet, points, boundsFor(0.5));
  EXPECT_GT(stats.inside, 50);
  EXPECT_GT(stats.cut, 50);
  for (int i = 500; i < 600; ++i) {
    EXPECT_GT(tet.signedDistance(points[static_cast<std::size_t>(i)]), 0.0);
    EXPECT_NEAR(
        tet.signedDistance(points[static_cast<std::size_t>(i)]),
        -test::boxSignedDistance(points[static_cast<std::size_t>(i)], Vec3(1, 1, 1), Vec3(2, 2, 2)),
        1e-12);
  }
}

TEST(DistanceRequest, OctreeBoundsAndGradient) {
  test::TempDir dir;
  octomap::OcTree tree(0.25);
  const test::Ball ball{{0.3, -0.7, 1.1}, 1.5};
  const test::VoxelGrid grid = test::voxelise(tree, {ball}, test::Voxelise::kCenterInside, 2);
  test::fill(tree, grid.occupied, grid.free);
  ASSERT_TRUE(tree.writeBinary(dir.file("ball.bt")));
  ObstacleSpec spec;
  spec.kind = geometry::ObstacleKind::kOctomap;
  spec.source = geometry::FileSource{};
  spec.name = "map";
  spec.scene_file = "scene.json";
  spec.key = "obstacles[0]";
  spec.file()->path = spec.file()->path_as_written = dir.file("ball.bt");
  spec.file()->scale = 1.0;
  // A rigid motion with scale 2: bounds are scene units, the search map units.
  spec.file()->transform = Eigen::Matrix4d::Identity();
  spec.file()->transform.topLeftCorner<3, 3>() =
      2.0 * Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  spec.file()->transform.topRightCorner<3, 1>() = Vec3(5, -3, 2);
  const OctreeObstacle octree(spec);
  const auto points = pointsAround(octree, 4.0, 400, 6);
  const BoundStats stats = checkBounds(octree, points, boundsFor(1.0));
  EXPECT_GT(stats.inside, 20);
  EXPECT_GT(stats.cut, 100);
  for (const Vec3& p : points) {
    const double bound = 0.3;
    const DistanceResult r = octree.distance(p, DistanceRequest::bounded(bound));
    if (r.distance < octree.signedDistance(p)) {
      EXPECT_EQ(r.distance, bound);
      EXPECT_FALSE(r.has_nearest);
    }
    EXPECT_EQ(r.primitive_id, -1);
  }
  int checked = 0;
  const int agree = gradientAgreements(octree, points, 1e-6, 1e-3, 1e-5, &checked);
  EXPECT_GT(checked, 300);
  EXPECT_GE(agree, checked * 95 / 100);
}

TEST(DistanceRequest, DistanceFieldIgnoresTheBoundAndGivesTheInterpolantsGradient) {
  const MeshObstacle mesh(test::icosphere(2, 2.0));
  DistanceFieldOptions options;
  options.cell = 0.2;
  options.margin = 1.0;
  const auto field = DistanceField::build(mesh, options);
  const auto points = pointsAround(*field, 1.5, 400, 7);
  const BoundStats stats = checkBounds(*field, points, boundsFor(1.0));
  EXPECT_GT(stats.inside, 20);
  EXPECT_EQ(stats.cut, 0);
  for (const Vec3& p : points) {
    const DistanceResult plain = field->distance(p, DistanceRequest{});
    EXPECT_FALSE(plain.has_gradient);
    EXPECT_FALSE(plain.has_nearest);
    EXPECT_EQ(plain.primitive_id, -1);
  }
  // The interpolant is smooth inside each cell: finite differences with a
  // step far below the cell agree except across cell faces.
  int checked = 0;
  const int agree = gradientAgreements(*field, points, 1e-7, 0.0, 1e-5, &checked);
  EXPECT_GE(agree, checked * 95 / 100);
}

// An obstacle with only signedDistance() gets the default: the bound is
// ignored (allowed) and the answers are signedDistance()'s.
TEST(DistanceRequest, DefaultImplementationAnswersSignedDistance) {
  class Plane final : public Obstacle {
   public:
    double signedDistance(const Vec3& p) const override { return p.z(); }
    Aabb bounds() const override { return {Vec3(-1, -1, -1), Vec3(1, 1, 0)}; }
    geometry::ObstacleKind kind() const override { return geometry::ObstacleKind::kOther; }
  };
  const Plane plane;
  const auto points = pointsAround(plane, 2.0, 100, 8);
  const BoundStats stats = checkBounds(plane, points, boundsFor(1.0));
  EXPECT_EQ(stats.cut, 0);
  EXPECT_GT(stats.inside, 10);
}

}  // namespace
}  // namespace cannula::geometry
