#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <thread>

#include "cannula/core/error.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

using test::icosphere;
using Vec3 = Eigen::Vector3d;

// Exact references: the distance to the nearest triangle by brute force, and
// the inside test by the generalised winding number (solid angles).
double bruteDistance(const TriangleMesh& m, const Vec3& p) {
  double best = INFINITY;
  for (const auto& t : m.triangles) {
    const Vec3 &a = m.vertices[t[0]], &b = m.vertices[t[1]], &c = m.vertices[t[2]];
    // Minimise over a fine barycentric search? No: exact via projections.
    const Vec3 n = (b - a).cross(c - a);
    const Vec3 q = p - n.dot(p - a) / n.squaredNorm() * n;
    const double u = (c - b).cross(q - b).dot(n), v = (a - c).cross(q - c).dot(n),
                 w = (b - a).cross(q - a).dot(n);
    double d2;
    if (u >= 0 && v >= 0 && w >= 0) {
      d2 = (p - q).squaredNorm();
    } else {
      auto seg = [&](const Vec3& x, const Vec3& y) {
        const double s = std::clamp((p - x).dot(y - x) / (y - x).squaredNorm(), 0.0, 1.0);
        return (p - (x + s * (y - x))).squaredNorm();
      };
      d2 = std::min({seg(a, b), seg(b, c), seg(c, a)});
    }
    best = std::min(best, d2);
  }
  return std::sqrt(best);
}

double windingNumber(const TriangleMesh& m, const Vec3& p) {
  double total = 0;
  for (const auto& t : m.triangles) {
    const Vec3 a = m.vertices[t[0]] - p, b = m.vertices[t[1]] - p, c = m.vertices[t[2]] - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    total += 2 * std::atan2(a.dot(b.cross(c)),
                            la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb);
  }
  return total / (4 * M_PI);
}

Vec3 randomDirection(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  return Vec3(g(rng), g(rng), g(rng)).normalized();
}

TEST(MeshObstacle, ClosedIcosphereAgreesWithTheAnalyticSphere) {
  const Vec3 c(1, -2, 0.5);
  const double R = 2.0;
  const TriangleMesh m = icosphere(3, R, c);
  const MeshObstacle mesh(m);
  ASSERT_TRUE(mesh.closed());
  EXPECT_EQ(mesh.type(), "mesh");
  // The surface lies between the inradius and R: its distance differs from
  // the sphere's by at most R - inradius (the discretisation error).
  const double eps = R - test::minDistanceToTriangles(m, c);
  ASSERT_GT(eps, 0.0);
  ASSERT_LT(eps, 0.01 * R);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int inside = 0;
  for (int n = 0; n < 600; ++n) {
    // Outside, near (within a few eps) and inside, including near the centre.
    const double radius = n % 3 == 0   ? R * (1 + 2 * u(rng))
                          : n % 3 == 1 ? R + 6 * eps * (u(rng) - 0.5)
                                       : R * u(rng);
    const Vec3 p = c + radius * randomDirection(rng);
    const double d = mesh.signedDistance(p);
    EXPECT_NEAR(d, (p - c).norm() - R, eps + 1e-12) << "radius " << radius;
    EXPECT_NEAR(std::abs(d), bruteDistance(m, p), 1e-12);
    if (d < 0) ++inside;
  }
  EXPECT_GT(inside, 200);
}

TEST(MeshObstacle, CubeMeshIsTheExactBoxAtFacesEdgesAndCorners) {
  const Vec3 lo(-1, 0, 2), hi(1, 3, 2.5);
  const MeshObstacle box(test::boxMesh(lo, hi));
  ASSERT_TRUE(box.closed());
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-2.5, 5.0);
  for (int n = 0; n < 2000; ++n) {
    const Vec3 p(u(rng), u(rng), u(rng) * 0.4 + 2.2);
    EXPECT_NEAR(box.signedDistance(p), test::boxSignedDistance(p, lo, hi), 1e-12) << p.transpose();
  }
  // Straight out of edges and corners, and along inner bisectors.
  for (const Vec3& p : {Vec3(1.5, 3.5, 2.25), Vec3(1.5, 3.5, 3.0), Vec3(-1.2, -0.2, 1.8),
                        Vec3(0.9, 2.9, 2.4), Vec3(-0.95, 0.05, 2.05), Vec3(0, 1.5, 2.25)})
    EXPECT_NEAR(box.signedDistance(p), test::boxSignedDistance(p, lo, hi), 1e-12) << p.transpose();
}

TEST(MeshObstacle, NonConvexTorusSignMatchesTheWindingNumber) {
  // Torus (major 2, minor 0.7): saddle vertices inside the hole.
  TriangleMesh m;
  const int nu = 48, nv = 24;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double a = 2 * M_PI * i / nu, b = 2 * M_PI * j / nv;
      m.vertices.emplace_back((2 + 0.7 * std::cos(b)) * std::cos(a),
                              (2 + 0.7 * std::cos(b)) * std::sin(a), 0.7 * std::sin(b));
    }
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const int a = i * nv + j, b = ((i + 1) % nu) * nv + j, c = ((i + 1) % nu) * nv + (j + 1) % nv,
                d = i * nv + (j + 1) % nv;
      m.triangles.push_back({a, b, c});
      m.triangles.push_back({a, c, d});
    }
  const MeshObstacle torus(m);
  ASSERT_TRUE(torus.closed());
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-3.2, 3.2);
  int inside = 0;
  for (int n = 0; n < 800; ++n) {
    const Vec3 p(u(rng), u(rng), u(rng) * 0.4);
    const double d = torus.signedDistance(p);
    EXPECT_NEAR(std::abs(d), bruteDistance(m, p), 1e-12);
    if (std::abs(d) < 1e-9) continue;
    const double w = windingNumber(m, p);
    EXPECT_NEAR(w, d < 0 ? 1.0 : 0.0, 1e-6) << p.transpose() << " d " << d;
    inside += d < 0;
    // And the analytic torus, within the facets' sagitta.
    const double ref = std::hypot(std::hypot(p.x(), p.y()) - 2, p.z()) - 0.7;
    EXPECT_NEAR(d, ref, 0.02);
  }
  EXPECT_GT(inside, 50);
}

TEST(MeshObstacle, InsideOutAndShuffledOrientationIsRepaired) {
  TriangleMesh m = icosphere(2, 1.0);
  const MeshObstacle reference(m);
  for (std::size_t f = 0; f < m.triangles.size(); f += 3)
    std::swap(m.triangles[f][1], m.triangles[f][2]);
  const MeshObstacle shuffled(m);
  for (auto& t : m.triangles) std::swap(t[1], t[2]);
  const MeshObstacle inverted(m);
  ASSERT_TRUE(shuffled.closed());
  ASSERT_TRUE(inverted.closed());
  for (const Vec3& p : {Vec3(0, 0, 0), Vec3(0.3, 0.2, -0.5), Vec3(2, 0, 0), Vec3(0, 1.01, 0)}) {
    EXPECT_NEAR(shuffled.signedDistance(p), reference.signedDistance(p), 1e-14);
    EXPECT_NEAR(inverted.signedDistance(p), reference.signedDistance(p), 1e-14);
  }
  EXPECT_LT(inverted.signedDistance({0, 0, 0}), -0.9);
}

TEST(MeshObstacle, TriangleSoupIsWeldedAndDegenerateTrianglesDropped) {
  const TriangleMesh m = icosphere(2, 1.0);
  TriangleMesh soup;
  for (const auto& t : m.triangles) {
    const int base = static_cast<int>(soup.vertices.size());
    for (int k : t) soup.vertices.push_back(m.vertices[k]);
    soup.triangles.push_back({base, base + 1, base + 2});
  }
  soup.triangles.push_back({0, 0, 1});  // repeated vertex
  soup.vertices.push_back(soup.vertices[0] * 0.5 + soup.vertices[1] * 0.5);
  soup.triangles.push_back({0, 1, static_cast<int>(soup.vertices.size()) - 1});  // zero area
  const MeshObstacle welded(soup);
  EXPECT_TRUE(welded.closed());
  EXPECT_EQ(welded.vertexCount(), m.vertices.size());
  EXPECT_EQ(welded.triangleCount(), m.triangles.size());
  const auto boundary = welded.boundaryMesh();
  ASSERT_TRUE(boundary.has_value());
  EXPECT_EQ(boundary->triangles.size(), m.triangles.size());
  EXPECT_NEAR(welded.signedDistance({0, 0, 0}), MeshObstacle(m).signedDistance({0, 0, 0}), 1e-15);
}

TEST(MeshObstacle, OpenMeshAskedToBeASurfaceIsUnsigned) {
  TriangleMesh m = icosphere(2, 1.0);
  m.triangles.pop_back();
  MeshObstacleOptions surface;
  surface.surface = true;
  const MeshObstacle open(m, surface);
  EXPECT_FALSE(open.closed());
  EXPECT_EQ(open.sign(), MeshSign::kUnsigned);
  std::mt19937_64 rng(8);
  for (int n = 0; n < 200; ++n) {
    const Vec3 p = 1.5 * std::uniform_real_distribution<double>(0, 1)(rng) * randomDirection(rng);
    const double d = open.signedDistance(p);
    EXPECT_GE(d, 0.0);
    EXPECT_NEAR(d, bruteDistance(m, p), 1e-12);
  }
}

TEST(MeshObstacle, DegenerateInputIsRefused) {
  EXPECT_THROW(MeshObstacle(TriangleMesh{}), std::invalid_argument);
  TriangleMesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  flat.triangles = {{0, 1, 2}};
  EXPECT_THROW(MeshObstacle{flat}, std::invalid_argument);
  TriangleMesh nan = icosphere(0);
  nan.vertices[3].y() = std::nan("");
  EXPECT_THROW(MeshObstacle{nan}, std::invalid_argument);
  TriangleMesh bad_index = icosphere(0);
  bad_index.triangles[0][1] = 99;
  EXPECT_THROW(MeshObstacle{bad_index}, std::invalid_argument);
}

TEST(MeshObstacle, NearestPointAndGradientAgreeWithTheDistance) {
  const TriangleMesh m = icosphere(2, 1.5, Vec3(0.2, 0.1, -0.3));
  const MeshObstacle mesh(m);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(0, 1);
  for (int n = 0; n < 300; ++n) {
    const bool outside = n % 2 == 0;
    const Vec3 p = Vec3(0.2, 0.1, -0.3) +
                   (outside ? 1.6 + 2 * u(rng) : 1.2 + 0.2 * u(rng)) * randomDirection(rng);
    const DistanceResult r = mesh.distance(p);
    ASSERT_TRUE(r.has_nearest);
    EXPECT_NEAR(r.distance, mesh.signedDistance(p), 1e-15);
    EXPECT_NEAR((p - r.nearest_W).norm(), std::abs(r.distance), 1e-12);
    EXPECT_NEAR(mesh.signedDistance(r.nearest_W), 0.0, 1e-12);
    EXPECT_NEAR(r.gradient_W.norm(), 1.0, 1e-12);
    if (!outside) {
      EXPECT_LT(r.distance, 0.0);
      continue;  // inside a convex mesh the medial axis defeats finite differences
    }
    const double h = 1e-6;  // outside a convex set the distance is C1
    for (int k = 0; k < 3; ++k) {
      const Vec3 e = Vec3::Unit(k) * h;
      const double fd = (mesh.signedDistance(p + e) - mesh.signedDistance(p - e)) / (2 * h);
      EXPECT_NEAR(r.gradient_W[k], fd, 1e-6);
    }
  }
  // On the surface: the feature's unit pseudonormal, outward.
  const DistanceResult on = mesh.distance(m.vertices[5]);
  EXPECT_NEAR(on.distance, 0.0, 1e-15);
  EXPECT_GT(on.gradient_W.dot(m.vertices[5] - Vec3(0.2, 0.1, -0.3)), 0.9);
}

TEST(MeshObstacle, SignedDistanceIsOneLipschitz) {
  const MeshObstacle mesh(icosphere(2, 1.0));
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  for (int n = 0; n < 2000; ++n) {
    const Vec3 p(u(rng), u(rng), u(rng)), q = p + 0.05 * randomDirection(rng);
    EXPECT_LE(std::abs(mesh.signedDistance(p) - mesh.signedDistance(q)), (p - q).norm() + 1e-12);
  }
}

TEST(MeshObstacle, ThreadsGetExactlyTheSerialAnswers) {
  const MeshObstacle mesh(icosphere(4, 1.0));
  std::vector<Vec3> points;
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1.6, 1.6);
  for (int n = 0; n < 4000; ++n) points.emplace_back(u(rng), u(rng), u(rng));
  std::vector<double> serial(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) serial[i] = mesh.signedDistance(points[i]);
  const int kThreads = 4;
  const std::size_t kStrides[kThreads] = {1, 3, 7, 11};  // coprime to 4000: permutations
  std::vector<std::vector<double>> got(kThreads, std::vector<double>(points.size()));
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      for (int rep = 0; rep < 2; ++rep)
        for (std::size_t i = 0; i < points.size(); ++i) {
          const std::size_t j = (i * kStrides[t] + rep) % points.size();  // different orders
          got[t][j] = mesh.distance(points[j]).distance;
        }
    });
  for (auto& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) EXPECT_EQ(got[t], serial) << "thread " << t;
}

// ---- files -------------------------------------------------------------------

struct Format {
  const char* name;
  const char* ext;
};

void writeFormat(const std::string& fmt, const std::string& path, const TriangleMesh& m) {
  if (fmt == "stl-ascii") test::writeStl(path, m, false);
  if (fmt == "stl-binary") test::writeStl(path, m, true);
  if (fmt == "obj") test::writeObj(path, m);
  if (fmt == "ply") test::writePly(path, m);
  if (fmt == "off") test::writeOff(path, m);
}

TEST(MeshFile, EveryFormatAndUnitAgreesWithTheAnalyticSphere) {
  test::TempDir dir;
  // File in mm about the origin; scene in cm; the transform turns and moves it.
  const double R_mm = 15.0;
  const TriangleMesh file_mesh = icosphere(3, R_mm);
  const double eps_mm = R_mm - test::minDistanceToTriangles(file_mesh, Vec3::Zero());
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  X.topRightCorner<3, 1>() = Vec3(10, 12, 8);  // cm
  for (const std::string fmt : {"stl-ascii", "stl-binary", "obj", "ply", "off"}) {
    for (const auto& [unit, scale] :
         std::vector<std::pair<std::string, double>>{{"mm", 0.1}, {"cm", 1.0}, {"m", 100.0}}) {
      const std::string ext = fmt.substr(0, 3);
      const std::string path = dir.file("sphere-" + fmt + "." + ext);
      // Same mesh, written in this unit: scene radius is always 1.5 cm.
      TriangleMesh m = file_mesh;
      for (auto& v : m.vertices) v *= 0.1 / scale;
      writeFormat(fmt, path, m);
      ObstacleSpec spec;
      spec.kind = geometry::ObstacleKind::kMesh;
      spec.source = geometry::FileSource{};
      spec.file()->path = path;
      spec.file()->scale = scale;
      spec.file()->transform = X;
      const auto obstacle = loadObstacle(spec);
      EXPECT_EQ(obstacle->type(), "mesh");
      const auto* mesh = dynamic_cast<const MeshObstacle*>(obstacle.get());
      ASSERT_NE(mesh, nullptr);
      EXPECT_TRUE(mesh->closed()) << fmt;
      EXPECT_EQ(mesh->vertexCount(), file_mesh.vertices.size()) << fmt << ": welded";
      const double R = 1.5, eps = eps_mm * 0.1 + (fmt == "stl-binary" ? 1e-6 : 1e-12);  // float32
      std::mt19937_64 rng(3);
      for (int n = 0; n < 60; ++n) {
        const double r = n % 3 == 0 ? 2.5 : n % 3 == 1 ? R + 0.01 : 0.6;
        const Vec3 p = Vec3(10, 12, 8) + r * randomDirection(rng);
        EXPECT_NEAR(mesh->signedDistance(p), (p - Vec3(10, 12, 8)).norm() - R, eps)
            << fmt << " " << unit;
      }
      const Aabb box = mesh->bounds();
      EXPECT_NEAR((box.max - box.min).maxCoeff(), 2 * R, 0.2);
    }
  }
}

std::string loadError(const ObstacleSpec& spec) {
  try {
    loadObstacle(spec);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

ObstacleSpec meshSpec(const std::string& path) {
  ObstacleSpec spec;
  spec.kind = geometry::ObstacleKind::kMesh;
  spec.source = geometry::FileSource{};
  spec.file()->path = path;
  return spec;
}

TEST(MeshFile, BadFilesAreInputErrorsNamingTheFile) {
  test::TempDir dir;
  const TriangleMesh m = icosphere(1);
  // Missing, folder, empty, garbage.
  for (const std::string& path : {dir.file("missing.stl"), dir.path().string()}) {
    const std::string e = loadError(meshSpec(path));
    EXPECT_EQ(e.rfind(path + ": ", 0), 0u) << e;
  }
  const std::string empty = dir.write("empty.stl", "");
  EXPECT_EQ(loadError(meshSpec(empty)).rfind(empty + ": ", 0), 0u);
  const std::string no_facets = dir.write("nofacets.stl", "solid x\nendsolid x\n");
  EXPECT_EQ(loadError(meshSpec(no_facets)).rfind(no_facets + ": ", 0), 0u);
  const std::string garbage = dir.write("garbage.obj", "this is not\na mesh\n");
  EXPECT_EQ(loadError(meshSpec(garbage)).rfind(garbage + ": ", 0), 0u)
      << loadError(meshSpec(garbage));
  // Truncated binary STL: the header promises more triangles than follow.
  const std::string full = dir.file("full.stl");
  test::writeStl(full, m, true);
  const std::string bytes = test::readText(full);
  const std::string truncated = dir.write("truncated.stl", bytes.substr(0, bytes.size() - 30));
  const std::string te = loadError(meshSpec(truncated));
  EXPECT_EQ(te.rfind(truncated + ": ", 0), 0u) << te;
  // A NaN vertex, in text and binary formats.
  TriangleMesh nan = m;
  nan.vertices[2].x() = std::nan("");
  for (const std::string fmt : {"obj", "stl-ascii", "stl-binary", "off"}) {
    const std::string path = dir.file("nan-" + fmt + "." + fmt.substr(0, 3));
    writeFormat(fmt, path, nan);
    const std::string e = loadError(meshSpec(path));
    EXPECT_EQ(e.rfind(path + ": ", 0), 0u) << fmt << ": " << e;
  }
  // Only degenerate (zero-area) triangles.
  const std::string flat = dir.write("flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n");
  EXPECT_EQ(loadError(meshSpec(flat)).rfind(flat + ": ", 0), 0u) << loadError(meshSpec(flat));
}

TEST(MeshFile, UnreadableFileIsAnInputError) {
  test::TempDir dir;
  const std::string path = dir.file("locked.stl");
  test::writeStl(path, icosphere(1), false);
  ASSERT_EQ(::chmod(path.c_str(), 0), 0);
  ASSERT_EQ(::chmod(dir.path().c_str(), 0755), 0);
  // Root reads everything: drop to nobody in a child process first.
  EXPECT_EXIT(
      {
        if (::geteuid() == 0 && (::setgid(65534) != 0 || ::setuid(65534) != 0)) std::_Exit(9);
        try {
          loadObstacle(meshSpec(path));
        } catch (const InputError& e) {
          std::fprintf(stderr, "%s\n", e.what());
          std::_Exit(2);
        }
        std::_Exit(0);
      },
      ::testing::ExitedWithCode(2), "locked.stl: cannot be read: Permission denied");
}

TEST(MeshFile, OpenMeshWarnsOnceHowItIsSigned) {
  test::TempDir dir;
  TriangleMesh m = icosphere(1);
  m.triangles.pop_back();
  const std::string path = dir.file("open.obj");
  test::writeObj(path, m);
  ::testing::internal::CaptureStderr();
  const auto obstacle = loadObstacle(meshSpec(path));
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(
      err.find(path + ": not closed (3 open edges, 0 non-manifold, 0 misoriented); inside decided"
                      " by the generalised winding number"),
      std::string::npos)
      << err;
  EXPECT_EQ(err.find('\n'), err.size() - 1) << "one line";
  EXPECT_LT(obstacle->signedDistance({0, 0, 0}), -0.5);
}

}  // namespace
}  // namespace cannula::geometry
