// The one sphere tessellation (geometry/sphere_mesh.h) and the one binary STL
// writer (geometry/stl_writer.h), read back through readMeshFile.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <set>
#include <stdexcept>
#include <utility>

#include "cannula/core/error.h"
#include "cannula/core/math.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/geometry/sphere_mesh.h"
#include "cannula/geometry/stl_writer.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

double signedVolume(const TriangleMesh& m, const Eigen::Vector3d& c) {
  double v = 0.0;
  for (const auto& t : m.triangles)
    v += (m.vertices[t[0]] - c).dot((m.vertices[t[1]] - c).cross(m.vertices[t[2]] - c)) / 6.0;
  return v;
}

TEST(SphereMesh, ClosedOutwardAndOnTheSphere) {
  const Eigen::Vector3d c(1.0, -2.0, 3.0);
  const double r = 1.7;
  for (int rings : {2, 3, 12}) {
    const TriangleMesh m = sphereMesh(c, r, rings);
    EXPECT_EQ(m.triangles.size(), static_cast<std::size_t>(4 * rings * (rings - 1)));
    EXPECT_EQ(m.vertices.size(), static_cast<std::size_t>(2 * rings * (rings - 1) + 2));
    for (const Eigen::Vector3d& v : m.vertices) EXPECT_NEAR((v - c).norm(), r, 1e-12);
    // Closed and consistently oriented: every directed edge once, and its reverse once.
    std::set<std::pair<int, int>> edges;
    for (const auto& t : m.triangles) {
      for (int k = 0; k < 3; ++k) EXPECT_TRUE(edges.insert({t[k], t[(k + 1) % 3]}).second);
      const Eigen::Vector3d a = m.vertices[t[0]] - c, b = m.vertices[t[1]] - c,
                            d = m.vertices[t[2]] - c;
      EXPECT_GT(a.dot(b.cross(d)), 0.0);  // outward: counter-clockwise seen from outside
    }
    for (const auto& [from, to] : edges) EXPECT_EQ(edges.count({to, from}), 1u);
    // Inscribed: a little less than the sphere, closer with more rings.
    const double sphere = 4.0 / 3.0 * kPi * r * r * r;
    const double volume = signedVolume(m, c);
    EXPECT_GT(volume, 0.0);
    EXPECT_LT(volume, sphere);
    if (rings == 12) {
      EXPECT_NEAR(volume, sphere, 0.03 * sphere);
    }
  }
  EXPECT_THROW(sphereMesh(c, r, 1), InputError);
}

TEST(SphereMesh, RingsForTriangleCounts) {
  EXPECT_EQ(sphereRingsForTriangles(3333), 29);  // 3248 triangles
  EXPECT_EQ(sphereRingsForTriangles(33333), 92);
  EXPECT_EQ(sphereRingsForTriangles(166666), 205);
  EXPECT_EQ(sphereRingsForTriangles(1280), 18);  // 1224: the export's sphere obstacles
  EXPECT_EQ(sphereRingsForTriangles(8), 2);
  EXPECT_EQ(sphereRingsForTriangles(0), 2);
}

TEST(BinaryStl, LayoutHeaderCountNormalsAndVertices) {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {2, 0, 0}, {0, 3, 0}, {1, 1, 1}};
  m.triangles = {{0, 1, 2}, {3, 3, 3}};  // the second is degenerate
  const std::string s = binaryStl(m, "cannula test");
  ASSERT_EQ(s.size(), 84u + 2u * 50u);
  EXPECT_EQ(s.substr(0, 80), "cannula test" + std::string(68, ' '));
  std::uint32_t n = 0;
  std::memcpy(&n, s.data() + 80, 4);
  EXPECT_EQ(n, 2u);
  float f[12];
  std::memcpy(f, s.data() + 84, sizeof f);
  const float expected[12] = {0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0};
  for (int k = 0; k < 12; ++k) EXPECT_EQ(f[k], expected[k]) << k;
  std::memcpy(f, s.data() + 134, 3 * sizeof(float));
  for (int k = 0; k < 3; ++k) EXPECT_EQ(f[k], 0.0f) << "degenerate: zero normal";
  EXPECT_EQ(s.substr(132, 2), std::string(2, '\0'));
  // A long header is cut to 80 bytes; "solid" would read as ASCII STL.
  EXPECT_EQ(binaryStl(m, std::string(100, 'h')).substr(0, 81), std::string(80, 'h') + '\x02');
  EXPECT_THROW(binaryStl(m, "solid sphere"), std::invalid_argument);
}

TEST(BinaryStl, PartsAreOneSurfaceInOrderAndReadBackThroughReadMeshFile) {
  const Eigen::Vector3d c0(1.0, 2.0, -1.0), c1(6.0, 2.0, -1.0);
  const TriangleMesh a = sphereMesh(c0, 1.5, 6), b = sphereMesh(c1, 0.5, 3);
  const std::string both = binaryStl({&a, &b}, "two spheres");
  // One count, then a's triangles, then b's.
  EXPECT_EQ(both.substr(84), binaryStl(a, "x").substr(84) + binaryStl(b, "x").substr(84));
  std::uint32_t n = 0;
  std::memcpy(&n, both.data() + 80, 4);
  EXPECT_EQ(n, a.triangles.size() + b.triangles.size());
  test::TempDir dir;
  const TriangleMesh read = readMeshFile(dir.write("spheres.stl", both));
  ASSERT_EQ(read.triangles.size(), a.triangles.size() + b.triangles.size());
  // Facets weld back into the shared vertices of both spheres.
  EXPECT_EQ(read.vertices.size(), a.vertices.size() + b.vertices.size());
  for (const Eigen::Vector3d& v : read.vertices) {
    const double r = std::min(std::abs((v - c0).norm() - 1.5), std::abs((v - c1).norm() - 0.5));
    EXPECT_LT(r, 1e-6);
  }
  // Still outward: the enclosed volume is the two spheres' (inscribed) volumes.
  EXPECT_NEAR(signedVolume(read, Eigen::Vector3d::Zero()),
              signedVolume(a, Eigen::Vector3d::Zero()) + signedVolume(b, Eigen::Vector3d::Zero()),
              1e-5);
}

}  // namespace
}  // namespace cannula::geometry
