// Closedness and sign of meshes as real files bring them: zero-area and tiny
// slivers that close a surface (through the file readers, in mm, cm and m),
// holes (winding-number sign over the triangles and caps), flipped and
// non-manifold triangles, non-finite and overflowing input; distances against
// brute force, the hierarchical winding number against the exact sum, and
// the distance field's sign against the mesh's.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "cannula/core/error.h"
#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "geometry/mesh_sign_test_util.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

using Vec3 = Eigen::Vector3d;
using test::randomUnit;

constexpr double kR = 10.0;  // mm
const Vec3 kCentre(1.0, -2.0, 0.5);

// Three zero-area slivers and three of about 1e-7 mm^2 (under assimp's
// former 1e-6 cut, like the capped aorta's 7.5e-8 .. 7.4e-7 mm^2).
TriangleMesh sliverSphereMm() {
  const TriangleMesh plain = test::icosphere(3, kR, kCentre);
  const double edge =
      (plain.vertices[plain.triangles[0][0]] - plain.vertices[plain.triangles[0][1]]).norm();
  const double tiny = 2 * 1e-7 / edge;  // area ~ edge * offset / 2 = 1e-7 mm^2
  return test::sliveredSphere(3, kR, kCentre, {0.0, 0.0, 0.0, tiny, tiny, tiny});
}

double smallestArea(const TriangleMesh& m) {
  double smallest = INFINITY;
  for (const auto& t : m.triangles)
    smallest = std::min(smallest, 0.5 * (m.vertices[t[1]] - m.vertices[t[0]])
                                            .cross(m.vertices[t[2]] - m.vertices[t[0]])
                                            .norm());
  return smallest;
}

// Points inside (radius < 0.9 R), outside (> 1.05 R) and near each sliver.
void expectSphereSigns(const MeshObstacle& mesh, const TriangleMesh& m, const std::string& what) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  for (int n = 0; n < 400; ++n) {
    const double r = n % 2 ? 0.9 * kR * u(rng) : kR * (1.05 + u(rng));
    const Vec3 p = kCentre + r * randomUnit(rng);
    const double d = mesh.signedDistance(p);
    ASSERT_EQ(d < 0, r < kR) << what << " at radius " << r;
  }
  // Just off every vertex (a sliver's raised corner among them), both sides.
  for (const Vec3& v : m.vertices) {
    const Vec3 out = (v - kCentre).normalized();
    EXPECT_GT(mesh.signedDistance(v + 1e-3 * out), 0.0) << what;
    EXPECT_LT(mesh.signedDistance(v - 1e-3 * out), 0.0) << what;
  }
}

ObstacleSpec meshSpec(const std::string& path, double scale) {
  ObstacleSpec spec;
  spec.kind = geometry::ObstacleKind::kMesh;
  spec.source = geometry::FileSource{};
  spec.file()->path = path;
  spec.file()->scale = scale;
  return spec;
}

TEST(MeshSign, TinyAndZeroAreaSliversKeepAClosedMeshClosedInMmCmAndM) {
  const TriangleMesh mm = sliverSphereMm();
  ASSERT_LT(smallestArea(mm), 1e-6);
  test::TempDir dir;
  std::size_t triangles = 0;
  for (const auto& [unit, file_per_mm] :
       std::vector<std::pair<std::string, double>>{{"mm", 1.0}, {"cm", 0.1}, {"m", 0.001}}) {
    for (const std::string fmt : {"obj", "stl"}) {
      const std::string path = dir.file("sliver-" + unit + "." + fmt);
      const TriangleMesh file = test::scaled(mm, file_per_mm);
      if (fmt == "obj")
        test::writeObj(path, file);
      else
        test::writeStl(path, file, true);
      ::testing::internal::CaptureStderr();
      const auto mesh = loadMeshObstacle(meshSpec(path, 1.0 / file_per_mm));  // scene in mm
      const std::string err = ::testing::internal::GetCapturedStderr();
      const std::string what = fmt + " in " + unit;
      EXPECT_TRUE(mesh->closed()) << what << ": " << mesh->describe();
      EXPECT_EQ(mesh->sign(), MeshSign::kPseudonormal) << what;
      EXPECT_EQ(err, "") << what;
      // The same verdict whatever the units: every triangle kept.
      if (triangles == 0) triangles = mesh->triangleCount();
      EXPECT_EQ(mesh->triangleCount(), triangles) << what;
      EXPECT_EQ(mesh->triangleCount(), mm.triangles.size()) << what;
      EXPECT_LT(mesh->signedDistance(kCentre), -0.9 * kR) << what;
      expectSphereSigns(*mesh, mm, what);
    }
  }
}

TEST(MeshSign, ZeroAreaSliverKeepsTheDistanceExactAndTheSignRight) {
  const TriangleMesh m = test::sliveredSphere(2, kR, kCentre, {0.0, 0.0, 0.0, 0.0});
  const MeshObstacle mesh(m);
  ASSERT_TRUE(mesh.closed()) << mesh.describe();
  EXPECT_EQ(mesh.topology().zero_area_kept, 4u);
  EXPECT_EQ(mesh.triangleCount(), m.triangles.size());
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(0, 1);
  for (int n = 0; n < 300; ++n) {
    // Near a sliver's midpoint corner (the last vertices), or anywhere.
    const Vec3 base = n % 2 ? m.vertices[m.vertices.size() - 1 - n % 4] : kCentre;
    const Vec3 p = base + (n % 2 ? 0.5 : 1.5 * kR) * u(rng) * randomUnit(rng);
    const double d = mesh.signedDistance(p);
    EXPECT_NEAR(std::abs(d), test::bruteDistance(m, p), 1e-12 * kR);
    // The sign: the winding number of the closed mesh, brute force.
    const double w = test::bruteWindingNumber(m, p);
    if (std::abs(d) > 1e-9) {
      EXPECT_EQ(d<0, w> 0.5) << "w " << w << " d " << d;
    }
  }
  expectSphereSigns(mesh, m, "zero-area slivers");
}

TEST(MeshSign, SliverDistancesAgreeWithLongDoubleBruteForce) {
  // Single slivers of shrinking width (down to collinear), as surfaces.
  MeshObstacleOptions surface;
  surface.surface = true;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (double width : {1e-3, 1e-6, 1e-9, 1e-12, 1e-15, 0.0}) {
    TriangleMesh sliver;
    sliver.vertices = {{0, 0, 0}, {1, 0, 0}, {0.3, width, 0.2 * width}, {0.5, 0.5, 1.0}};
    sliver.triangles = {{0, 1, 2}, {0, 1, 3}};  // one real triangle keeps it a mesh
    const MeshObstacle mesh(sliver, surface);
    for (int n = 0; n < 500; ++n) {
      const Vec3 p =
          Vec3(0.5, 0, 0) + Vec3(u(rng), 1e-3 * u(rng), 1e-3 * u(rng)) * (n % 2 ? 1.0 : 1e-4);
      EXPECT_NEAR(mesh.signedDistance(p), test::bruteDistance(sliver, p), 1e-13) << width;
    }
  }
}

TEST(MeshSign, DanglingZeroAreaTriangleIsDroppedWhenTheMeshClosesWithout) {
  TriangleMesh m = test::icosphere(2, kR, kCentre);
  const std::size_t n = m.triangles.size();
  const auto t = m.triangles[0];
  m.vertices.push_back(0.5 * (m.vertices[t[0]] + m.vertices[t[1]]));
  m.triangles.push_back({t[0], t[1], static_cast<int>(m.vertices.size()) - 1});
  const MeshObstacle mesh(m);
  EXPECT_TRUE(mesh.closed());
  EXPECT_EQ(mesh.triangleCount(), n);
  EXPECT_EQ(mesh.topology().zero_area_dropped, 1u);
}

TEST(MeshSign, SphereWithAHoleIsSolidByWindingNumberWithTheHoleCapped) {
  const TriangleMesh m = test::holedSphere(3, kR, kCentre, 0.9);
  const MeshObstacle mesh(m);
  EXPECT_FALSE(mesh.closed());
  ASSERT_EQ(mesh.sign(), MeshSign::kWindingNumber);
  const MeshTopology& t = mesh.topology();
  EXPECT_GT(t.open_edges, 3u);
  EXPECT_EQ(t.non_manifold_edges, 0u);
  EXPECT_EQ(t.misoriented_edges, 0u);
  EXPECT_EQ(t.holes, 1u);
  EXPECT_EQ(t.cap_triangles, t.open_edges);  // a fan over the loop
  EXPECT_EQ(mesh.describe().rfind("not closed (" + std::to_string(t.open_edges) +
                                      " open edges, 0 non-manifold, 0 misoriented); inside decided "
                                      "by the generalised winding number",
                                  0),
            0u)
      << mesh.describe();
  EXPECT_LT(mesh.signedDistance(kCentre), -0.8 * kR);
  EXPECT_NEAR(mesh.windingNumber(kCentre), 1.0, 0.01);
  // Signs: the full sphere's wherever the hole is not nearer; the distance
  // is to the triangles and the cap.
  const TriangleMesh surface = *mesh.boundaryMesh();
  ASSERT_EQ(surface.triangles.size(), m.triangles.size() + t.cap_triangles);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(0, 1);
  for (int n = 0; n < 600; ++n) {
    const double r = kR * 1.6 * u(rng);
    const Vec3 p = kCentre + r * randomUnit(rng);
    const double d = mesh.signedDistance(p);
    EXPECT_NEAR(std::abs(d), test::bruteDistance(surface, p), 1e-12 * kR);
    if (r < 0.85 * kR) {
      EXPECT_LT(d, 0.0) << r;
    }
    if (r > 1.05 * kR) {
      EXPECT_GT(d, 0.0) << r;
    }
    // Looking into the hole from outside: the cap is in the way.
    const Vec3 above = kCentre + Vec3(0, 0, kR * (1.0 + u(rng)));
    EXPECT_NEAR(mesh.signedDistance(above), test::bruteDistance(surface, above), 1e-12 * kR);
    EXPECT_LT(mesh.signedDistance(above), test::bruteDistance(m, above) - 1e-3 * kR);
  }
}

TEST(MeshSign, HoledMeshSignedDistanceIsOneLipschitz) {
  const MeshObstacle mesh(test::holedSphere(3, kR, kCentre, 0.8));
  ASSERT_EQ(mesh.sign(), MeshSign::kWindingNumber);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-1.5 * kR, 1.5 * kR);
  int across = 0;
  for (int n = 0; n < 4000; ++n) {
    // Pairs about the hole's rim half the time: the sign changes there.
    const Vec3 p = n % 2 ? kCentre + Vec3(u(rng), u(rng), u(rng))
                         : kCentre + Vec3(0.3 * u(rng), 0.3 * u(rng), 0.8 * kR + 0.3 * u(rng));
    const Vec3 q = p + 0.2 * kR * std::abs(u(rng)) / (1.5 * kR) * randomUnit(rng);
    const double dp = mesh.signedDistance(p), dq = mesh.signedDistance(q);
    if ((dp < 0) != (dq < 0)) ++across;
    EXPECT_LE(std::abs(dp - dq), (p - q).norm() * (1 + 1e-12) + 1e-12)
        << p.transpose() << " / " << q.transpose();
  }
  EXPECT_GT(across, 50);
}

TEST(MeshSign, HierarchicalWindingNumberMatchesTheExactSumOfSolidAngles) {
  for (const bool holed : {false, true}) {
    const TriangleMesh m =
        holed ? test::holedSphere(4, kR, kCentre, 0.7) : test::icosphere(4, kR, kCentre);
    const MeshObstacle mesh(m);
    const TriangleMesh surface = *mesh.boundaryMesh();  // triangles and caps
    std::mt19937_64 rng(holed ? 21 : 22);
    std::uniform_real_distribution<double> u(0, 1);
    double worst = 0.0;
    for (int n = 0; n < 600; ++n) {
      // Near the surface (within 2 % of R) a third of the time, else anywhere out to 3 R.
      const double r = n % 3 == 0 ? kR * (0.98 + 0.04 * u(rng)) : 3 * kR * u(rng);
      const Vec3 p = kCentre + r * randomUnit(rng);
      const double exact = test::bruteWindingNumber(surface, p);
      const double fast = mesh.windingNumber(p);
      worst = std::max(worst, std::abs(fast - exact));
      EXPECT_EQ(fast > 0.5, exact > 0.5) << p.transpose();
    }
    EXPECT_LT(worst, 0.02) << (holed ? "holed" : "closed");
  }
  // Without caps the triangles alone give fractions near the hole: the caps
  // make it integral.
  const TriangleMesh m = test::holedSphere(3, kR, kCentre, 0.7);
  const Vec3 below_hole = kCentre + Vec3(0, 0, 0.5 * kR);
  EXPECT_LT(test::bruteWindingNumber(m, below_hole), 0.95);
  EXPECT_NEAR(MeshObstacle(m).windingNumber(below_hole), 1.0, 0.01);
}

TEST(MeshSign, FlippedTrianglesAreReorientedWithOrWithoutAHole) {
  for (const bool holed : {false, true}) {
    const TriangleMesh m =
        holed ? test::holedSphere(3, kR, kCentre, 0.9) : test::icosphere(3, kR, kCentre);
    const MeshObstacle reference(m);
    const MeshObstacle mesh(test::flipped(m, 3));
    EXPECT_EQ(mesh.closed(), !holed);
    EXPECT_EQ(mesh.topology().misoriented_edges, 0u);
    std::mt19937_64 rng(4);
    std::uniform_real_distribution<double> u(0, 1);
    for (int n = 0; n < 300; ++n) {
      const Vec3 p = kCentre + 1.5 * kR * u(rng) * randomUnit(rng);
      EXPECT_NEAR(mesh.signedDistance(p), reference.signedDistance(p), 1e-12 * kR) << holed;
    }
  }
}

TEST(MeshSign, TrustedOrientationWithFlippedTrianglesIsSignedByWindingNumber) {
  // A tetrahedral mesh's boundary keeps its orientation; misoriented edges
  // are capped against: a flipped triangle's cap is itself, twice, which
  // cancels its error; a patch of flipped neighbours gets a fan that sags
  // below it by a little, the solid's boundary there (so only near the
  // surface may the sign differ, and inside distances may be smaller).
  const TriangleMesh m = test::icosphere(3, kR, kCentre);
  MeshObstacleOptions trusted;
  trusted.kind = ObstacleKind::kTetMesh;
  trusted.orient_outward = false;
  const MeshObstacle mesh(test::flipped(m, 17), trusted);
  EXPECT_FALSE(mesh.closed());
  EXPECT_GT(mesh.topology().misoriented_edges, 0u);
  ASSERT_EQ(mesh.sign(), MeshSign::kWindingNumber);
  const MeshObstacle reference(m);
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> u(0, 1);
  for (int n = 0; n < 300; ++n) {
    const Vec3 p = kCentre + 1.5 * kR * u(rng) * randomUnit(rng);
    const double d = mesh.signedDistance(p), expected = reference.signedDistance(p);
    if (expected >= 0) {
      EXPECT_NEAR(d, expected, 1e-12 * kR);  // the caps lie inside the convex sphere
    } else {
      EXPECT_LE(std::abs(d), std::abs(expected) + 1e-12 * kR);
      if (expected < -0.01 * kR) {
        EXPECT_LT(d, 0.0) << p.transpose();
      }
    }
  }
}

TEST(MeshSign, NonManifoldFinIsPartOfTheObstacleAndTheSphereStaysSolid) {
  TriangleMesh m = test::icosphere(2, kR, kCentre);
  const auto t = m.triangles[0];
  const Vec3 tip = kCentre + 2.0 * ((m.vertices[t[0]] + m.vertices[t[1]]) / 2 - kCentre);
  m.vertices.push_back(tip);
  m.triangles.push_back(
      {t[0], t[1], static_cast<int>(m.vertices.size()) - 1});  // a fin on edge 0-1
  const MeshObstacle mesh(m);
  EXPECT_FALSE(mesh.closed());
  EXPECT_EQ(mesh.topology().non_manifold_edges, 1u);
  EXPECT_EQ(mesh.topology().open_edges, 2u);
  ASSERT_EQ(mesh.sign(), MeshSign::kWindingNumber);
  EXPECT_LT(mesh.signedDistance(kCentre), -0.9 * kR);
  const Vec3 beside_fin =
      0.5 * (tip + m.vertices[t[0]]) +
      1e-3 * (m.vertices[t[1]] - m.vertices[t[0]]).cross(tip - kCentre).normalized();
  EXPECT_GT(mesh.signedDistance(beside_fin), 0.0);
  EXPECT_LT(mesh.signedDistance(beside_fin), 2e-3);
}

TEST(MeshSign, DistanceFieldSignAgreesWithTheMeshForClosedHoledAndSurfaceMeshes) {
  MeshObstacleOptions sheet;
  sheet.surface = true;
  const TriangleMesh holed = test::holedSphere(3, kR, kCentre, 0.6);
  struct Case {
    const char* name;
    TriangleMesh mesh;
    MeshObstacleOptions options;
    MeshSign sign;
  };
  const std::vector<Case> cases = {
      {"closed", test::icosphere(3, kR, kCentre), {}, MeshSign::kPseudonormal},
      {"holed", holed, {}, MeshSign::kWindingNumber},
      {"surface", holed, sheet, MeshSign::kUnsigned}};
  for (const Case& c : cases) {
    const MeshObstacle mesh(c.mesh, c.options);
    ASSERT_EQ(mesh.sign(), c.sign) << c.name;
    DistanceFieldOptions o;
    o.cell = 1.0;
    o.margin = 3.0;
    const auto field = DistanceField::build(mesh, o);
    int inside = 0, checked = 0;
    for (int k = 0; k < field->nodes()[2]; ++k)
      for (int j = 0; j < field->nodes()[1]; ++j)
        for (int i = 0; i < field->nodes()[0]; ++i) {
          const Vec3 p = field->origin() + field->cell() * Vec3(i, j, k);
          const double d = mesh.signedDistance(p);
          if (std::abs(d) < field->cell()) continue;  // away from the surface
          ++checked;
          if (d < 0) ++inside;
          ASSERT_EQ(field->node(i, j, k) < 0, d < 0) << c.name << " at " << p.transpose();
          EXPECT_NEAR(field->node(i, j, k), d, 0.25 * field->cell()) << c.name;
        }
    EXPECT_GT(checked, 5000) << c.name;
    if (c.sign == MeshSign::kUnsigned)
      EXPECT_EQ(inside, 0);
    else
      EXPECT_GT(inside, 500) << c.name;
  }
}

TEST(MeshSign, NonFiniteAndFarQueriesNeverIndexOutOfRange) {
  for (const bool holed : {false, true}) {
    const MeshObstacle mesh(holed ? test::holedSphere(2, kR, kCentre, 0.9)
                                  : test::icosphere(2, kR, kCentre));
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = INFINITY;
    EXPECT_TRUE(std::isnan(mesh.signedDistance(Vec3(nan, 0, 0))));
    EXPECT_TRUE(std::isnan(mesh.signedDistance(Vec3(0, inf, 0))));
    EXPECT_TRUE(std::isnan(mesh.signedDistanceToTriangle(Vec3(0, 0, -inf), 0)));
    EXPECT_FALSE(mesh.distance(Vec3(nan, 0, 0)).has_nearest);
    // 1e300 away: squares overflow; the box distance, finite and positive.
    for (const Vec3& far : {Vec3(1e300, 0, 0), Vec3(-1e300, 1e300, 3), Vec3(0, 0, 1e200)}) {
      const double d = mesh.signedDistance(far);
      EXPECT_TRUE(std::isfinite(d)) << far.transpose();
      EXPECT_GT(d, 0.99 * far.stableNorm()) << far.transpose();
      EXPECT_LE(d, far.stableNorm() + 2 * kR);
      const DistanceResult r = mesh.distance(far);
      EXPECT_NEAR(r.gradient_W.norm(), 1.0, 1e-12);
    }
  }
}

TEST(MeshSign, OverflowingOrUnderflowingCoordinatesAreRefused) {
  const TriangleMesh m = test::icosphere(1, 1.0);
  EXPECT_THROW(MeshObstacle(test::scaled(m, 1e100)), std::invalid_argument);
  EXPECT_THROW(MeshObstacle(test::scaled(m, 1e-60)), std::invalid_argument);
  EXPECT_NO_THROW(MeshObstacle(test::scaled(m, 1e50)));
  EXPECT_NO_THROW(MeshObstacle(test::scaled(m, 1e-40)));
  // Through the loader: a 1e100 scale transform is one line of bad input.
  test::TempDir dir;
  const std::string path = dir.file("ball.obj");
  test::writeObj(path, m);
  ObstacleSpec spec = meshSpec(path, 1.0);
  spec.file()->transform.topLeftCorner<3, 3>() *= 1e100;
  try {
    loadMeshObstacle(spec);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find("overflow"), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
  // Large but sane: distances stay finite and exact.
  const MeshObstacle big(test::scaled(m, 1e50));
  EXPECT_NEAR(big.signedDistance(Vec3::Zero()) / 1e50, MeshObstacle(m).signedDistance(Vec3::Zero()),
              1e-12);
  EXPECT_NEAR(big.signedDistance(Vec3(3e50, 0, 0)) / 1e50,
              MeshObstacle(m).signedDistance(Vec3(3, 0, 0)), 1e-12);
}

TEST(MeshSign, LoaderWarnsWhatItFoundAndHowItDecided) {
  test::TempDir dir;
  const std::string path = dir.file("holed.obj");
  test::writeObj(path, test::holedSphere(2, kR, kCentre, 0.9));
  ::testing::internal::CaptureStderr();
  const auto mesh = loadMeshObstacle(meshSpec(path, 1.0));
  std::string err = ::testing::internal::GetCapturedStderr();
  const std::string expected = "cannula: warning: " + path + ": not closed (" +
                               std::to_string(mesh->topology().open_edges) +
                               " open edges, 0 non-manifold, 0 misoriented); inside decided by the "
                               "generalised winding number";
  EXPECT_EQ(err.rfind(expected, 0), 0u) << err;
  EXPECT_EQ(err.find('\n'), err.size() - 1) << err;
  // "surface": true is an unsigned sheet, without a warning.
  ObstacleSpec sheet = meshSpec(path, 1.0);
  sheet.file()->surface = true;
  ::testing::internal::CaptureStderr();
  const auto surface = loadMeshObstacle(sheet);
  err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(err, "");
  EXPECT_EQ(surface->sign(), MeshSign::kUnsigned);
  EXPECT_GT(surface->signedDistance(kCentre), 0.8 * kR);
}

}  // namespace
}  // namespace cannula::geometry
