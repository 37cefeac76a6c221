// DistanceField's "triangles" build steps on their own
// (geometry/triangle_field.h) on tiny grids against brute force: the band
// seeding, the propagation beyond it, the fallback for unreached nodes, the
// signs, and the whole build against DistanceField::build.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "geometry/mesh_sign_test_util.h"
#include "geometry/mesh_test_util.h"
#include "triangle_distance.h"
#include "triangle_field.h"

namespace cannula::geometry {
namespace {

using detail::Grid;
using Vec3 = Eigen::Vector3d;

const Vec3 kCentre(0.1, -0.2, 0.3);

// 12^3 nodes 0.3 apart about kCentre, a little beyond a unit sphere.
Grid tinyGrid() {
  Grid g;
  g.origin = kCentre - Vec3::Constant(1.6);
  g.cell = 0.3;
  g.n = {12, 12, 12};
  return g;
}

// The smallest squared distance from p to the triangles, as the build
// computes each one.
double bruteDistance2(const TriangleMesh& m, const Vec3& p) {
  double best = INFINITY;
  for (const auto& t : m.triangles) {
    const Vec3 c =
        detail::closestOnTriangle(p, m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]).point;
    best = std::min(best, (p - c).squaredNorm());
  }
  return best;
}

float distanceTo(const TriangleMesh& m, const Vec3& p, std::int32_t f) {
  const auto& t = m.triangles[static_cast<std::size_t>(f)];
  return static_cast<float>(
      (p - detail::closestOnTriangle(p, m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]).point)
          .norm());
}

TEST(TriangleField, BandSeedingIsExactWithinTheBandAgainstBruteForce) {
  const TriangleMesh m = test::icosphere(1, 1.0, kCentre);
  const Grid g = tinyGrid();
  const double band = 1.5 * g.cell;
  const detail::TriangleField field = detail::seedBand(m, g, band, 1);
  const std::vector<std::uint8_t> exact = detail::markExact(field.dist, band);
  std::size_t in_band = 0, seeded_outside = 0;
  for (std::size_t idx = 0; idx < g.count(); ++idx) {
    const Vec3 p = g.point(idx);
    const auto truth = static_cast<float>(std::sqrt(bruteDistance2(m, p)));
    if (truth <= band) {
      ++in_band;
      EXPECT_EQ(field.dist[idx], truth) << idx;
      EXPECT_EQ(exact[idx], 1) << idx;
    } else {
      EXPECT_EQ(exact[idx], 0) << idx;
    }
    if (std::isfinite(field.dist[idx])) {
      // Some triangle's distance, never below the nearest one's.
      ASSERT_GE(field.nearest[idx], 0);
      EXPECT_EQ(field.dist[idx], distanceTo(m, p, field.nearest[idx]));
      EXPECT_GE(field.dist[idx], truth);
      seeded_outside += truth > band;
    } else {
      EXPECT_EQ(field.nearest[idx], -1);
    }
  }
  EXPECT_GT(in_band, 100u);
  EXPECT_GT(seeded_outside, 0u);  // the grown boxes reach beyond the band
}

TEST(TriangleField, BandSeedingDoesNotDependOnTheThreads) {
  const TriangleMesh m = test::holedSphere(2, 1.0, kCentre, 0.5);
  const Grid g = tinyGrid();
  const detail::TriangleField one = detail::seedBand(m, g, 0.45, 1);
  for (unsigned workers : {2u, 3u, 5u, 12u, 40u}) {
    const detail::TriangleField many = detail::seedBand(m, g, 0.45, workers);
    EXPECT_EQ(std::memcmp(one.dist.data(), many.dist.data(), one.dist.size() * sizeof(float)), 0)
        << workers;
    EXPECT_EQ(one.nearest, many.nearest) << workers;
  }
}

TEST(TriangleField, PropagationReachesEveryNodeAndKeepsTheBand) {
  const TriangleMesh m = test::icosphere(1, 1.0, kCentre);
  const Grid g = tinyGrid();
  const double band = 1.5 * g.cell;
  detail::TriangleField field = detail::seedBand(m, g, band, 2);
  const detail::TriangleField seeded = field;
  const std::vector<std::uint8_t> exact = detail::markExact(field.dist, band);
  detail::propagate(m, g, exact, field);
  double worst = 0.0;
  for (std::size_t idx = 0; idx < g.count(); ++idx) {
    const Vec3 p = g.point(idx);
    const auto truth = static_cast<float>(std::sqrt(bruteDistance2(m, p)));
    if (exact[idx]) {
      EXPECT_EQ(field.dist[idx], seeded.dist[idx]);
      EXPECT_EQ(field.nearest[idx], seeded.nearest[idx]);
    }
    ASSERT_GE(field.nearest[idx], 0) << idx;
    EXPECT_EQ(field.dist[idx], distanceTo(m, p, field.nearest[idx])) << idx;
    EXPECT_GE(field.dist[idx], truth) << idx;
    worst = std::max(worst, double(field.dist[idx]) - truth);
  }
  // An upper bound, and close: the descent finds the nearest triangle of a
  // convex mesh.
  EXPECT_LE(worst, 1e-6);
}

TEST(TriangleField, UnreachedNodesAskTheMesh) {
  const TriangleMesh m = test::icosphere(1, 1.0, kCentre);
  const MeshObstacle mesh(m);
  const Grid g = tinyGrid();
  detail::TriangleField field;
  field.dist.assign(g.count(), 1.0f);
  field.nearest.assign(g.count(), 3);
  const std::size_t inside = g.index(6, 5, 5), far = g.index(0, 0, 0);
  field.dist[inside] = std::numeric_limits<float>::infinity();
  field.dist[far] = std::numeric_limits<float>::quiet_NaN();
  detail::fillUnreached(detail::MeshFieldSource(mesh), g, field);
  EXPECT_EQ(field.dist[inside], static_cast<float>(-mesh.signedDistance(g.point(inside))));
  EXPECT_EQ(field.dist[far], static_cast<float>(mesh.signedDistance(g.point(far))));
  EXPECT_EQ(field.nearest[inside], -1);
  EXPECT_EQ(field.nearest[far], -1);
  EXPECT_EQ(field.dist[1], 1.0f);
  EXPECT_EQ(field.nearest[1], 3);
}

// The signs of every node agree with the mesh's; magnitudes are kept off
// the seeds and the mesh's own there.
void expectSignsOfTheMesh(const TriangleMesh& m) {
  const MeshObstacle mesh(m);
  const TriangleMesh boundary = *mesh.boundaryMesh();
  const Grid g = tinyGrid();
  const double band = 1.5 * g.cell;
  detail::TriangleField field = detail::seedBand(boundary, g, band, 2);
  const std::vector<std::uint8_t> exact = detail::markExact(field.dist, band);
  detail::propagate(boundary, g, exact, field);
  detail::fillUnreached(detail::MeshFieldSource(mesh), g, field);
  const detail::TriangleField unsigned_field = field;
  detail::assignSigns(detail::MeshFieldSource(mesh), g, exact, field);
  std::size_t inside = 0;
  for (std::size_t idx = 0; idx < g.count(); ++idx) {
    const double d = mesh.signedDistance(g.point(idx));
    EXPECT_EQ(field.dist[idx] < 0, d < 0) << idx;
    inside += d < 0;
    if (exact[idx])
      EXPECT_EQ(field.dist[idx], static_cast<float>(mesh.signedDistanceToTriangle(
                                     g.point(idx), static_cast<std::size_t>(field.nearest[idx]))));
    else
      EXPECT_EQ(std::abs(field.dist[idx]), unsigned_field.dist[idx]);
  }
  EXPECT_GT(inside, 100u);
}

TEST(TriangleField, SignsFromTheBandReachEveryNode) {
  {
    SCOPED_TRACE("closed: pseudonormals");
    expectSignsOfTheMesh(test::icosphere(1, 1.0, kCentre));
  }
  {
    SCOPED_TRACE("a hole: winding number over the triangles and caps");
    expectSignsOfTheMesh(test::holedSphere(2, 1.0, kCentre, 0.5));
  }
}

TEST(TriangleField, TheStepsMakeDistanceFieldBuildsValues) {
  for (const bool surface : {false, true}) {
    MeshObstacleOptions o;
    o.surface = surface;
    const MeshObstacle mesh(test::holedSphere(2, 1.0, kCentre, 0.5), o);
    DistanceFieldOptions fo;
    fo.cell = 0.2;
    fo.margin = 0.3;
    const auto field = DistanceField::build(mesh, fo);
    Grid g;
    g.origin = field->origin();
    g.cell = field->cell();
    g.n = field->nodes();
    const std::vector<float> values = detail::buildFromTriangles(mesh, g);
    ASSERT_EQ(values.size(), g.count());
    bool negative = false;
    for (int k = 0; k < g.n[2]; ++k)
      for (int j = 0; j < g.n[1]; ++j)
        for (int i = 0; i < g.n[0]; ++i) {
          const float v = values[g.index(i, j, k)];
          const float w = field->node(i, j, k);
          EXPECT_EQ(std::memcmp(&v, &w, sizeof v), 0);
          negative = negative || v < 0;
        }
    EXPECT_EQ(negative, !surface);
  }
}

}  // namespace
}  // namespace cannula::geometry

namespace cannula::geometry {
namespace {

// 64^3 nodes 0.05 apart about kCentre: layers and passes large enough to be
// shared among threads (each share is at least 2048 nodes).
Grid sharedGrid() {
  Grid g;
  g.origin = kCentre - Vec3::Constant(1.6);
  g.cell = 0.05;
  g.n = {64, 64, 64};
  return g;
}

TEST(TriangleField, PropagationDoesNotDependOnTheThreads) {
  // An open sphere: around the hole's rim the nearest triangle comes from
  // the side, so the correction passes have work to do.
  const TriangleMesh m = test::holedSphere(3, 1.0, kCentre, 0.5);
  const Grid g = sharedGrid();
  const double band = 1.5 * g.cell;
  const detail::TriangleField seeded = detail::seedBand(m, g, band, 2);
  const std::vector<std::uint8_t> exact = detail::markExact(seeded.dist, band);
  detail::TriangleField one = seeded;
  detail::propagate(m, g, exact, one, 1);
  for (unsigned workers : {2u, 3u, 8u}) {
    detail::TriangleField many = seeded;
    detail::propagate(m, g, exact, many, workers);
    EXPECT_EQ(std::memcmp(one.dist.data(), many.dist.data(), one.dist.size() * sizeof(float)), 0)
        << workers;
    EXPECT_EQ(one.nearest, many.nearest) << workers;
  }
}

TEST(TriangleField, PropagatedNodesOfAnOpenSphereAreItsExactDistance) {
  // Every node against brute force over all triangles: an upper bound
  // everywhere (the distance to the triangle it names), and close to the
  // exact distance around the rim too (where the walk alone, without the
  // correction passes, errs by half a cell).
  const TriangleMesh m = test::holedSphere(3, 1.0, kCentre, 0.5);
  Grid g = sharedGrid();
  g.cell = 0.1;
  g.n = {33, 33, 33};
  const double band = 1.5 * g.cell;
  detail::TriangleField field = detail::seedBand(m, g, band, 2);
  const std::vector<std::uint8_t> exact = detail::markExact(field.dist, band);
  detail::propagate(m, g, exact, field, 2);
  double worst = 0.0;
  for (std::size_t idx = 0; idx < g.count(); ++idx) {
    const Vec3 p = g.point(idx);
    const double truth = std::sqrt(bruteDistance2(m, p));
    ASSERT_GE(field.nearest[idx], 0) << idx;
    EXPECT_EQ(field.dist[idx], distanceTo(m, p, field.nearest[idx])) << idx;
    EXPECT_GE(field.dist[idx], static_cast<float>(truth)) << idx;
    worst = std::max(worst, double(field.dist[idx]) - truth);
  }
  EXPECT_LE(worst, 0.05 * g.cell);
}

TEST(TriangleField, PropagatedNodesOfABumpySurfaceStayNearItsExactDistance) {
  // A sphere whose vertices are pushed in and out at random: many medial
  // surfaces, where fronts meet at angles to the grid's axes. Every node
  // against brute force.
  TriangleMesh m = test::icosphere(2, 1.0);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> scale(0.7, 1.3);
  for (Vec3& v : m.vertices) v = kCentre + scale(rng) * v;
  Grid g = sharedGrid();
  g.cell = 0.1;
  g.n = {37, 37, 37};
  g.origin = kCentre - Vec3::Constant(1.8);
  const double band = 1.5 * g.cell;
  detail::TriangleField field = detail::seedBand(m, g, band, 2);
  const std::vector<std::uint8_t> exact = detail::markExact(field.dist, band);
  detail::propagate(m, g, exact, field, 2);
  double worst = 0.0;
  int off = 0;
  for (std::size_t idx = 0; idx < g.count(); ++idx) {
    const double truth = std::sqrt(bruteDistance2(m, g.point(idx)));
    EXPECT_GE(field.dist[idx], static_cast<float>(truth)) << idx;
    worst = std::max(worst, double(field.dist[idx]) - truth);
    off += double(field.dist[idx]) - truth > 0.01 * g.cell ? 1 : 0;
  }
  // Measured: worst 0.22 cells at one node, the only one above 0.01 cell of
  // 50653 (with 6 neighbours per layer step: the same worst, 3 nodes).
  EXPECT_LE(worst, 0.25 * g.cell);
  EXPECT_LE(off, 5);
}

TEST(TriangleField, WholeBuildDoesNotDependOnTheThreads) {
  for (const bool surface : {false, true}) {
    MeshObstacleOptions o;
    o.surface = surface;
    const MeshObstacle mesh(test::holedSphere(3, 1.0, kCentre, 0.5), o);
    const Grid g = sharedGrid();
    const std::vector<float> one = detail::buildFromTriangles(mesh, g, 1);
    for (unsigned workers : {2u, 5u}) {
      const std::vector<float> many = detail::buildFromTriangles(mesh, g, workers);
      ASSERT_EQ(one.size(), many.size());
      EXPECT_EQ(std::memcmp(one.data(), many.data(), one.size() * sizeof(float)), 0)
          << workers << (surface ? " surface" : " holed");
    }
  }
}

}  // namespace
}  // namespace cannula::geometry
