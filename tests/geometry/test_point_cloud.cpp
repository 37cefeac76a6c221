// Point cloud obstacles (`"type": "points"`): the k-d tree's signed distance
// against brute force over every ball, the documented inside value of
// overlapping balls, the PLY and XYZ readers (every PLY encoding, elements
// before and after the vertices, extra properties) and their refusals.
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <gtest/gtest.h>

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <cstring>
#include <random>

#include "cannula/core/error.h"
#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/point_cloud.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

using Vec3 = Eigen::Vector3d;
using test::TriangleMesh;

std::vector<Vec3> randomPoints(std::size_t n, unsigned seed, double extent) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-extent, extent);
  std::vector<Vec3> points(n);
  for (Vec3& p : points) p = Vec3(u(rng), u(rng), u(rng));
  return points;
}

double bruteForce(const std::vector<Vec3>& points, double r, const Vec3& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const Vec3& c : points) best = std::min(best, (p - c).norm());
  return best - r;
}

TEST(PointCloud, SignedDistanceMatchesBruteForceInsideAndOutside) {
  const std::vector<Vec3> points = randomPoints(2000, 7, 20.0);
  const double r = 0.8;
  const PointCloudObstacle cloud(points, r);
  int inside = 0;
  for (const Vec3& q : randomPoints(5000, 8, 24.0)) {
    const double expected = bruteForce(points, r, q);
    EXPECT_NEAR(cloud.signedDistance(q), expected, 1e-12) << q.transpose();
    const DistanceResult full = cloud.distance(q);
    EXPECT_NEAR(full.distance, expected, 1e-12);
    ASSERT_TRUE(full.has_nearest && full.has_gradient);
    EXPECT_NEAR(full.gradient_W.norm(), 1.0, 1e-12);
    // The nearest point is on the nearest ball's surface, the distance away.
    const Vec3& c = points[static_cast<std::size_t>(full.primitive_id)];
    EXPECT_NEAR((full.nearest_W - c).norm(), r, 1e-12);
    EXPECT_NEAR((q - full.nearest_W).norm(), std::abs(expected), 1e-9);
    inside += expected < 0;
  }
  // Points near the balls too: half of each within 1.5 r of a centre.
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-1.5 * r, 1.5 * r);
  for (std::size_t k = 0; k < 2000; ++k) {
    const Vec3 q = points[k] + Vec3(u(rng), u(rng), u(rng));
    const double expected = bruteForce(points, r, q);
    EXPECT_NEAR(cloud.signedDistance(q), expected, 1e-12);
    inside += expected < 0;
  }
  EXPECT_GT(inside, 200);  // the inside was exercised
  const Aabb box = cloud.bounds();
  for (const Vec3& c : points) {
    EXPECT_TRUE((c.array() - r >= box.min.array()).all());
    EXPECT_TRUE((c.array() + r <= box.max.array()).all());
  }
}

// Where balls overlap, the value inside is the depth in the deepest single
// ball: negative, and no deeper than the union's true depth.
TEST(PointCloud, InsideOverlappingBallsIsALowerBoundOnTheDepth) {
  const PointCloudObstacle cloud({Vec3(-0.5, 0, 0), Vec3(0.5, 0, 0)}, 1.0);
  EXPECT_DOUBLE_EQ(cloud.signedDistance(Vec3::Zero()), -0.5);
  // The union's boundary nearest the origin is the circle x = 0, radius
  // sqrt(1 - 0.25): the true signed distance is -0.866.
  EXPECT_GE(cloud.signedDistance(Vec3::Zero()), -std::sqrt(0.75));
  EXPECT_DOUBLE_EQ(cloud.signedDistance(Vec3(2.5, 0, 0)), 1.0);
  EXPECT_DOUBLE_EQ(cloud.signedDistance(Vec3(1.5, 0, 0)), 0.0);
}

TEST(PointCloud, RefusesBadConstruction) {
  EXPECT_THROW(PointCloudObstacle({}, 1.0), std::invalid_argument);
  EXPECT_THROW(PointCloudObstacle({Vec3::Zero()}, 0.0), std::invalid_argument);
  EXPECT_THROW(PointCloudObstacle({Vec3::Zero()}, std::nan("")), std::invalid_argument);
  EXPECT_THROW(PointCloudObstacle({Vec3(0, std::nan(""), 0)}, 1.0), std::invalid_argument);
}

// ---- files -----------------------------------------------------------------

const std::vector<Vec3> kPoints = {{1.5, -2.25, 3.0}, {0.0, 0.0, 0.0}, {-7.125, 8.5, 1e-3}};

template <class T>
void put(std::string& out, T v, bool big) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big) std::reverse(b, b + sizeof(T));
  out.append(reinterpret_cast<const char*>(b), sizeof(T));
}

// A PLY with a `face` element before the vertices (so a reader must read
// past lists), doubles for x, y, z among other properties, and a trailing
// element after them.
std::string plyFile(const std::string& format) {
  std::string header = "ply\nformat " + format +
                       " 1.0\ncomment written by the test\nelement face 2\n"
                       "property list uchar int vertex_indices\nelement vertex 3\n"
                       "property float nx\nproperty double x\nproperty double y\n"
                       "property uchar red\nproperty double z\nelement edge 1\n"
                       "property int vertex1\nproperty int vertex2\nend_header\n";
  if (format == "ascii") {
    std::string body = "3 0 1 2\n4 0 1 2 1\n";
    for (const Vec3& p : kPoints)
      body += "0.5 " + std::to_string(p.x()) + " " + std::to_string(p.y()) + " 200 " +
              std::to_string(p.z()) + "\n";
    return header + body + "0 1\n";
  }
  const bool big = format == "binary_big_endian";
  std::string body;
  put<unsigned char>(body, 3, big);
  for (int i : {0, 1, 2}) put<std::int32_t>(body, i, big);
  put<unsigned char>(body, 4, big);
  for (int i : {0, 1, 2, 1}) put<std::int32_t>(body, i, big);
  for (const Vec3& p : kPoints) {
    put<float>(body, 0.5f, big);
    put<double>(body, p.x(), big);
    put<double>(body, p.y(), big);
    put<unsigned char>(body, 200, big);
    put<double>(body, p.z(), big);
  }
  put<std::int32_t>(body, 0, big);
  put<std::int32_t>(body, 1, big);
  return header + body;
}

TEST(PointCloudFile, ReadsEveryPlyEncoding) {
  test::TempDir dir;
  for (const std::string format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    const std::string path = dir.write("cloud-" + format + ".ply", plyFile(format));
    const std::vector<Vec3> points = readPointCloudFile(path);
    ASSERT_EQ(points.size(), kPoints.size()) << format;
    for (std::size_t i = 0; i < points.size(); ++i)
      EXPECT_LE((points[i] - kPoints[i]).norm(), format == "ascii" ? 1e-6 : 0.0) << format;
  }
}

// PLY files written by a real library: assimp's exporter ("ply" is ASCII,
// "plyb" binary little endian, with normals and faces after the
// vertices), from an icosphere imported from STL.
TEST(PointCloudFile, ReadsThePlyFilesAssimpWrites) {
  test::TempDir dir;
  const TriangleMesh sphere = test::icosphere(2, 7.5, Vec3(1, -2, 3));
  test::writeStl(dir.file("sphere.stl"), sphere, true);
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(dir.file("sphere.stl"),
                                           aiProcess_JoinIdenticalVertices);  // as a user would
  ASSERT_NE(scene, nullptr) << importer.GetErrorString();
  for (const char* format : {"ply", "plyb"}) {
    const std::string path = dir.file(std::string("sphere-") + format + ".ply");
    Assimp::Exporter exporter;
    ASSERT_EQ(exporter.Export(scene, format, path), aiReturn_SUCCESS) << exporter.GetErrorString();
    const std::vector<Vec3> points = readPointCloudFile(path);
    // The STL's three corners a triangle (assimp keeps them apart: their
    // facet normals differ), so the same vertex set, each thrice or more
    // (STL rounds to float): each point is a vertex and each vertex a point.
    EXPECT_EQ(points.size(), 3 * sphere.triangles.size()) << format;
    const PointCloudObstacle cloud(points, 1.0);
    for (const Vec3& v : sphere.vertices) EXPECT_NEAR(cloud.signedDistance(v), -1.0, 1e-5);
    const PointCloudObstacle vertices(sphere.vertices, 1.0);
    for (const Vec3& p : points) EXPECT_NEAR(vertices.signedDistance(p), -1.0, 1e-5);
  }
}

TEST(PointCloudFile, ReadsXyzTextWithCommentsSeparatorsAndExtraColumns) {
  test::TempDir dir;
  const std::string path = dir.write("cloud.xyz",
                                     "# x y z nx ny nz\n"
                                     "1.5 -2.25 3 0 0 1\n"
                                     "\n"
                                     "0,0,0   # the origin\n"
                                     "-7.125;8.5;+1e-3\r\n");
  const std::vector<Vec3> points = readPointCloudFile(path);
  ASSERT_EQ(points.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(points[i], kPoints[i]);
  // .txt and .csv are read the same way.
  EXPECT_EQ(readPointCloudFile(dir.write("c.csv", "1,2,3\n")).size(), 1u);
  EXPECT_EQ(readPointCloudFile(dir.write("c.TXT", "1 2 3\n4 5 6")).size(), 2u);
}

// Every refusal names the file; none crashes or allocates what the file
// cannot hold.
TEST(PointCloudFile, RefusesMalformedFilesNamingThem) {
  test::TempDir dir;
  const std::string good = plyFile("binary_little_endian");
  struct Bad {
    std::string name, content, expect;
  };
  std::string huge = good;
  huge.replace(huge.find("element vertex 3"), 16, "element vertex 99999999999");
  std::string no_z = plyFile("ascii");
  no_z.replace(no_z.find("property double z"), 17, "property double w");
  const std::vector<Bad> bad = {
      {"truncated.ply", good.substr(0, good.size() - 20), "ends inside"},
      {"huge.ply", huge, "99999999999"},
      {"noz.ply", no_z, "x, y and z"},
      {"novertex.ply", "ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no vertex element"},
      {"noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "end_header"},
      {"format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n", "unknown PLY format"},
      {"type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
       "property"},
      {"word.ply",
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n1 2 three\n",
       "expected a number"},
      {"short.ply",
       "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n1 2 3\n",
       "the header says 2 vertices"},
      {"list.ply",
       std::string("ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list uint int "
                   "i\nelement vertex 1\nproperty float x\nproperty float y\nproperty float "
                   "z\nend_header\n\xff\xff\xff\x7f") +
           std::string(12, '\0'),
       "list longer"},
      {"nan.xyz", "1 2 3\nnan 0 0\n", "line 2: coordinate is not a finite number"},
      {"two.xyz", "1 2 3\n4 5\n", "line 2: expected three coordinates"},
      {"word.xyz", "1 2 x3\n", "line 1: expected a number"},
      {"empty.xyz", "# nothing\n\n", "no points"},
      {"cloud.las", "LASF", "unknown point cloud format \".las\""},
  };
  for (const Bad& b : bad) {
    const std::string path = dir.write(b.name, b.content);
    try {
      readPointCloudFile(path);
      ADD_FAILURE() << b.name << " was read";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path), std::string::npos) << what;
      EXPECT_NE(what.find(b.expect), std::string::npos) << b.name << ": " << what;
    }
  }
  EXPECT_THROW(readPointCloudFile(dir.file("missing.ply")), InputError);
}

// Through the loader: scale (file units) and transform apply to the points,
// the radius stays in scene units.
TEST(PointCloudFile, LoaderPlacesPointsAndKeepsTheRadiusInSceneUnits) {
  test::TempDir dir;
  ObstacleSpec spec =
      ObstacleSpec::fromFile(ObstacleKind::kPoints, dir.write("c.xyz", "1 0 0\n0 2 0\n"));
  FileSource& file = *spec.file();
  file.scale = 10.0;  // cm file, mm scene
  file.transform(0, 3) = 5.0;
  file.radius = 1.5;
  const auto obstacle = loadObstacle(spec);
  EXPECT_EQ(obstacle->type(), "points");
  EXPECT_NEAR(obstacle->signedDistance(Vec3(15, 0, 0)), -1.5, 1e-12);
  EXPECT_NEAR(obstacle->signedDistance(Vec3(5, 20, 4)), 2.5, 1e-12);
}

// The field cache tells clouds of one file with other radii apart (a field
// of 1 mm balls served for 2 mm ones would be wrong everywhere).
TEST(PointCloudFile, FieldCacheKeyHoldsTheRadius) {
  test::TempDir dir;
  ObstacleSpec spec =
      ObstacleSpec::fromFile(ObstacleKind::kPoints, dir.write("c.xyz", "1 0 0\n0 2 0\n"));
  spec.file()->radius = 1.0;
  const auto one = loadObstacle(spec);
  const std::uint64_t key_one = distanceFieldKey(*one, spec, DistanceFieldOptions{});
  EXPECT_EQ(key_one, distanceFieldKey(*one, spec, DistanceFieldOptions{}));
  spec.file()->radius = 2.0;
  const auto two = loadObstacle(spec);
  EXPECT_NE(key_one, distanceFieldKey(*two, spec, DistanceFieldOptions{}));
}

}  // namespace
}  // namespace cannula::geometry
