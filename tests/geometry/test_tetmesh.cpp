#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <sstream>
#include <thread>

#include "cannula/core/error.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/tetmesh_file.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

using Vec3 = Eigen::Vector3d;
const std::string kData = std::string(CANNULA_TEST_DATA_DIR) + "/tetmesh/";

Vec3 randomDirection(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  return Vec3(g(rng), g(rng), g(rng)).normalized();
}

ObstacleSpec tetSpec(const std::string& path, double scale = 1.0) {
  ObstacleSpec spec;
  spec.kind = geometry::ObstacleKind::kTetMesh;
  spec.source = geometry::FileSource{};
  spec.file()->path = path;
  spec.file()->scale = scale;
  return spec;
}

std::string loadError(const ObstacleSpec& spec) {
  try {
    loadObstacle(spec);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// The discretisation error of a sphere mesh about `c`: how far its boundary
// strays inside or outside radius R (computed from the mesh itself).
double sphereError(const TriangleMesh& boundary, const Vec3& c, double R) {
  double worst = 0;
  for (const auto& t : boundary.triangles)  // boundary vertices only, not interior nodes
    for (int k : t) worst = std::max(worst, std::abs((boundary.vertices[k] - c).norm() - R));
  return std::max(worst, R - test::minDistanceToTriangles(boundary, c));
}

void expectSphere(const Obstacle& o, const Vec3& c, double R, double eps, const std::string& what) {
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(0, 1);
  int inside = 0;
  for (int n = 0; n < 300; ++n) {
    const double r = n % 3 == 0   ? R * (1 + 2 * u(rng))
                     : n % 3 == 1 ? R + 4 * eps * (u(rng) - 0.5)
                                  : R * u(rng);
    const Vec3 p = c + r * randomDirection(rng);
    const double d = o.signedDistance(p);
    EXPECT_NEAR(d, (p - c).norm() - R, eps + 1e-9) << what << " r " << r;
    inside += d < 0;
  }
  EXPECT_GT(inside, 100) << what;
}

TEST(TetMesh, BoundaryOfOneTetrahedronIsOutwardWhateverItsOrientation) {
  TetMesh t;
  t.nodes = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  for (const std::array<int, 4> tet :
       {std::array<int, 4>{0, 1, 2, 3}, std::array<int, 4>{0, 2, 1, 3}}) {
    t.tets = {tet};
    const TriangleMesh b = tetMeshBoundary(t);
    ASSERT_EQ(b.triangles.size(), 4u);
    const Vec3 centroid(0.25, 0.25, 0.25);
    for (const auto& f : b.triangles) {
      const Vec3 &p = b.vertices[f[0]], &q = b.vertices[f[1]], &r = b.vertices[f[2]];
      EXPECT_GT((q - p).cross(r - p).dot(p - centroid), 0.0);
    }
    const MeshObstacle o(b, {ObstacleKind::kTetMesh, false});
    EXPECT_TRUE(o.closed());
    EXPECT_NEAR(o.signedDistance({0.1, 0.1, 0.1}), -0.1, 1e-15);
    EXPECT_NEAR(o.signedDistance({-0.5, 0.2, 0.2}), 0.5, 1e-15);
  }
}

TEST(TetMesh, InteriorFacesCancelAndACubeIsTheExactBox) {
  // 2 x 1 x 1 cells of size 0.5, 6 tetrahedra each.
  const TetMesh t = test::cubeCellsTetrahedra({{0, 0, 0}, {1, 0, 0}}, 0.5);
  const TriangleMesh b = tetMeshBoundary(t);
  EXPECT_EQ(b.triangles.size(), 20u);  // 10 squares of 2 triangles
  const MeshObstacle o(b, {ObstacleKind::kTetMesh, false});
  ASSERT_TRUE(o.closed());
  EXPECT_EQ(o.type(), "tetmesh");
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> u(-0.5, 1.5);
  for (int n = 0; n < 1000; ++n) {
    const Vec3 p(u(rng), u(rng) * 0.6, u(rng) * 0.6);
    EXPECT_NEAR(o.signedDistance(p), test::boxSignedDistance(p, Vec3::Zero(), Vec3(1, 0.5, 0.5)),
                1e-12);
  }
}

TEST(TetMesh, CavityInsideTheVolumeIsOutside) {
  // 3 x 3 x 3 cells without the middle one: the cavity's faces point into it.
  std::vector<Eigen::Vector3i> cells;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k)
        if (!(i == 1 && j == 1 && k == 1)) cells.emplace_back(i, j, k);
  const MeshObstacle o(tetMeshBoundary(test::cubeCellsTetrahedra(cells, 1.0)),
                       {ObstacleKind::kTetMesh, false});
  ASSERT_TRUE(o.closed());
  EXPECT_NEAR(o.signedDistance({1.5, 1.5, 1.5}), 0.5, 1e-12);  // centre of the cavity
  EXPECT_NEAR(o.signedDistance({1.5, 1.5, 1.2}), 0.2, 1e-12);
  EXPECT_NEAR(o.signedDistance({1.5, 1.5, 0.7}), -0.3, 1e-12);  // in the wall
  EXPECT_NEAR(o.signedDistance({1.5, 1.5, -1.0}), 1.0, 1e-12);  // outside
}

TEST(TetMesh, EveryFormatAgreesWithTheAnalyticSphereAndTheSurfaceMesh) {
  test::TempDir dir;
  // Cone tetrahedralisation of an icosphere, in m for a mm scene.
  const TriangleMesh sphere = test::icosphere(3, 0.012);
  const TetMesh tets = test::coneTetrahedra(sphere, Vec3::Zero());
  const Vec3 c(5, -3, 40);  // mm
  ObstacleSpec spec = ObstacleSpec::fromFile(ObstacleKind::kTetMesh, "");
  spec.file()->scale = 1000.0;
  spec.file()->transform.topRightCorner<3, 1>() = c;
  TriangleMesh sphere_mm = sphere;
  for (auto& v : sphere_mm.vertices) v = 1000.0 * v + c;
  const MeshObstacle surface(sphere_mm);
  const double eps = sphereError(sphere_mm, c, 12.0);
  ASSERT_LT(eps, 0.1);
  const std::vector<std::string> files = {"s22.msh", "s41.msh", "s.node",
                                          "s.ele",   "s42.vtk", "s51.vtk"};
  test::writeMsh(dir.file("s22.msh"), tets, "2.2");
  test::writeMsh(dir.file("s41.msh"), tets, "4.1");
  test::writeTetGen(dir.file("s"), tets);
  test::writeVtk(dir.file("s42.vtk"), tets, false);
  test::writeVtk(dir.file("s51.vtk"), tets, true);
  for (const std::string& f : files) {
    ObstacleSpec s = spec;
    s.file()->path = dir.file(f);
    const auto o = loadObstacle(s);
    const auto* mesh = dynamic_cast<const MeshObstacle*>(o.get());
    ASSERT_NE(mesh, nullptr) << f;
    EXPECT_TRUE(mesh->closed()) << f;
    EXPECT_EQ(mesh->type(), "tetmesh");
    EXPECT_EQ(mesh->triangleCount(), sphere.triangles.size()) << f;
    expectSphere(*o, c, 12.0, eps, f);
    std::mt19937_64 rng(2);
    for (int n = 0; n < 100; ++n) {
      const Vec3 p =
          c + 20 * std::uniform_real_distribution<double>(0, 1)(rng) * randomDirection(rng);
      EXPECT_NEAR(o->signedDistance(p), surface.signedDistance(p), 1e-9) << f;
    }
  }
}

TEST(TetMesh, GmshAndTetGenOutputsAreUnitSpheres) {
  for (const std::string f :
       {"gmsh_sphere_22.msh", "gmsh_sphere_41.msh", "tetgen_sphere.node", "tetgen_sphere.ele"}) {
    const TetMesh t = readTetMeshFile(kData + f);
    const TriangleMesh b = tetMeshBoundary(t);
    const double eps = sphereError(b, Vec3::Zero(), 1.0);
    ASSERT_LT(eps, 0.1) << f;
    ObstacleSpec s = tetSpec(kData + f, 10.0);  // cm file, mm scene
    const auto o = loadObstacle(s);
    EXPECT_TRUE(dynamic_cast<const MeshObstacle&>(*o).closed()) << f;
    expectSphere(*o, Vec3::Zero(), 10.0, 10.0 * eps, f);
  }
}

TEST(TetMesh, ThreadsGetExactlyTheSerialAnswers) {
  const auto o = loadObstacle(tetSpec(kData + "gmsh_sphere_41.msh"));
  std::vector<Vec3> points;
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> u(-1.3, 1.3);
  for (int n = 0; n < 3000; ++n) points.emplace_back(u(rng), u(rng), u(rng));
  std::vector<double> serial;
  for (const Vec3& p : points) serial.push_back(o->signedDistance(p));
  std::vector<double> a(points.size()), b(points.size());
  std::thread ta([&] {
    for (std::size_t i = 0; i < points.size(); ++i) a[i] = o->signedDistance(points[i]);
  });
  std::thread tb([&] {
    for (std::size_t i = points.size(); i-- > 0;) b[i] = o->distance(points[i]).distance;
  });
  ta.join();
  tb.join();
  EXPECT_EQ(a, serial);
  EXPECT_EQ(b, serial);
}

TEST(TetMesh, BadFilesAreInputErrorsNamingFileAndLine) {
  test::TempDir dir;
  const TetMesh good = test::coneTetrahedra(test::icosphere(0), Vec3::Zero());
  auto expectError = [&](const std::string& path, const std::string& where) {
    const std::string e = loadError(tetSpec(path));
    EXPECT_EQ(e.rfind(path + ": " + where, 0), 0u) << e;
    return e;
  };
  expectError(dir.file("missing.msh"), "no such file");
  expectError(dir.file("missing.vtk"), "no such file");
  // .msh without tetrahedra: only the point element.
  test::writeMsh(dir.file("notets.msh"), TetMesh{good.nodes, {}}, "2.2");
  EXPECT_NE(expectError(dir.file("notets.msh"), "").find("no tetrahedra"), std::string::npos);
  test::writeMsh(dir.file("notets41.msh"), TetMesh{good.nodes, {}}, "4.1");
  EXPECT_NE(expectError(dir.file("notets41.msh"), "").find("no tetrahedra"), std::string::npos);
  // Truncated inside $Nodes.
  test::writeMsh(dir.file("full.msh"), good, "2.2");
  const std::string text = test::readText(dir.file("full.msh"));
  const std::string cut = dir.write("cut.msh", text.substr(0, text.find("$EndNodes") - 20));
  EXPECT_NE(expectError(cut, "line ").find("unexpected end of file"), std::string::npos);
  // A NaN coordinate: line 11 is node 2 (3 format, 4 names, $Nodes, count, node 1).
  {
    std::vector<std::string> lines;
    std::istringstream in(text);
    for (std::string l; std::getline(in, l);) lines.push_back(l);
    ASSERT_EQ(lines[10].rfind("2 ", 0), 0u) << lines[10];
    lines[10] = "2 nan 0 0";
    std::string joined;
    for (const auto& l : lines) joined += l + "\n";
    const std::string path = dir.write("nan.msh", joined);
    EXPECT_NE(expectError(path, "line 11: ").find("not a finite number"), std::string::npos);
  }
  // Node index out of range, binary format, unsupported version.
  std::string oob = text;
  oob.replace(oob.rfind(" 13\n"), 4, " 99\n");
  EXPECT_NE(expectError(dir.write("oob.msh", oob), "line ").find("node 99"), std::string::npos);
  EXPECT_NE(expectError(dir.write("bin.msh", "$MeshFormat\n2.2 1 8\n"), "line 2: ").find("binary"),
            std::string::npos);
  EXPECT_NE(expectError(dir.write("v3.msh", "$MeshFormat\n3.0 0 8\n$EndMeshFormat\n"), "line 2: ")
                .find("not supported"),
            std::string::npos);
  expectError(dir.write("empty.msh", ""), "no $MeshFormat");
  // Zero-volume tetrahedron.
  TetMesh flat;
  flat.nodes = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  flat.tets = {{0, 1, 2, 3}};
  test::writeTetGen(dir.file("flat"), flat);
  EXPECT_NE(expectError(dir.file("flat.ele"), "").find("zero volume"), std::string::npos);
  // TetGen: .ele without its .node; node number out of range.
  dir.write("lonely.ele", "1 4 0\n1 1 2 3 4\n");
  expectError(dir.file("lonely.node"), "no such file");
  test::writeTetGen(dir.file("t"), good);
  dir.write("t.ele", "1 4 0\n# comment\n1 1 2 3 77\n");
  EXPECT_NE(expectError(dir.file("t.ele"), "line 3: ").find("node 77"), std::string::npos);
  // VTK: other dataset, empty binary, no tetrahedra, short cell.
  expectError(dir.write("poly.vtk", "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\n"),
              "line 4: ");
  // BINARY files are read by the VTK readers (geometry/vtk_file.h).
  expectError(dir.write("bin.vtk", "# vtk DataFile Version 3.0\nx\nBINARY\n"),
              "line 4: unexpected end of file (expected DATASET)");
  expectError(dir.write("tri.vtk",
                        "# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                        "POINTS 3 float\n0 0 0 1 0 0 0 1 0\nCELLS 1 4\n3 0 1 2\nCELL_TYPES 1\n5\n"),
              "no tetrahedral cells");
  expectError(
      dir.write("short.vtk",
                "# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                "POINTS 3 float\n0 0 0 1 0 0 0 1 0\nCELLS 1 4\n3 0 1 2\nCELL_TYPES 1\n10\n"),
      "line 8: ");
  expectError(dir.write("x.tet", "whatever"), "unknown tetrahedral mesh format");
}

}  // namespace
}  // namespace cannula::geometry
