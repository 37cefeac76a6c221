// Preprocessed meshes in the disk cache (MeshObstacle::serialize/deserialize,
// loadMeshObstacle with a DiskCache): read back, they answer every query bit
// for bit as the original; a corrupt or truncated entry is refused and
// rebuilt, never trusted.
#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "cannula/core/disk_cache.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "mesh_test_util.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

// Bitwise: the cached mesh must be the same computation, not a close one.
void expectSameAnswers(const MeshObstacle& a, const MeshObstacle& b) {
  EXPECT_EQ(a.sign(), b.sign());
  EXPECT_EQ(a.closed(), b.closed());
  EXPECT_EQ(a.triangleCount(), b.triangleCount());
  EXPECT_EQ(a.vertexCount(), b.vertexCount());
  EXPECT_EQ(a.describe(), b.describe());
  EXPECT_EQ(a.bounds().min, b.bounds().min);
  EXPECT_EQ(a.bounds().max, b.bounds().max);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2.5, 2.5);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    const DistanceResult ra = a.distance(p), rb = b.distance(p);
    ASSERT_EQ(ra.distance, rb.distance) << p.transpose();
    EXPECT_EQ(ra.nearest_W, rb.nearest_W);
    EXPECT_EQ(ra.gradient_W, rb.gradient_W);
    EXPECT_EQ(ra.primitive_id, rb.primitive_id);
    DistanceRequest bounded;
    bounded.upper_bound = 0.3;
    EXPECT_EQ(a.distance(p, bounded).distance, b.distance(p, bounded).distance);
    EXPECT_EQ(a.windingNumber(p), b.windingNumber(p));
  }
}

TriangleMesh openSphere() {  // a hole: signed by the winding number, capped
  TriangleMesh m = test::icosphere(3, 1.0);
  m.triangles.resize(m.triangles.size() - 3);
  return m;
}

TEST(MeshCache, ReadBackAnswersBitForBitAlike) {
  for (const TriangleMesh& m : {test::icosphere(3, 1.0), openSphere()}) {
    const MeshObstacle built(m);
    const std::string bytes = built.serialize();
    const auto back = MeshObstacle::deserialize(bytes);
    ASSERT_NE(back, nullptr);
    expectSameAnswers(built, *back);
    EXPECT_EQ(back->serialize(), bytes);
  }
  const MeshObstacle sheet(openSphere(), MeshObstacleOptions{ObstacleKind::kMesh, true, true});
  const auto back = MeshObstacle::deserialize(sheet.serialize());
  ASSERT_NE(back, nullptr);
  EXPECT_EQ(back->sign(), MeshSign::kUnsigned);
  expectSameAnswers(sheet, *back);
}

TEST(MeshCache, CorruptTruncatedOrForeignBytesAreRefused) {
  const std::string bytes = MeshObstacle(openSphere()).serialize();
  EXPECT_EQ(MeshObstacle::deserialize(""), nullptr);
  EXPECT_EQ(MeshObstacle::deserialize(bytes.substr(0, bytes.size() - 1)), nullptr);
  EXPECT_EQ(MeshObstacle::deserialize(bytes.substr(0, 20)), nullptr);
  EXPECT_EQ(MeshObstacle::deserialize(bytes + "x"), nullptr);
  for (std::size_t at : {std::size_t{0}, std::size_t{12}, bytes.size() / 3, bytes.size() - 1}) {
    std::string flipped = bytes;
    flipped[at] = static_cast<char>(flipped[at] ^ 0x10);
    EXPECT_EQ(MeshObstacle::deserialize(flipped), nullptr) << at;
  }
}

TEST(MeshCache, LoadMeshObstacleReadsTheCacheAndRebuildsABadEntry) {
  test::TempDir dir;
  const std::string stl = dir.file("ball.stl");
  test::writeStl(stl, test::icosphere(3, 1.0), true);
  ObstacleSpec spec = ObstacleSpec::fromFile(ObstacleKind::kMesh, stl);
  const DiskCache cache(dir.file("cache"));
  const auto uncached = loadMeshObstacle(spec);
  const auto first = loadMeshObstacle(spec, &cache);  // built and written
  std::vector<std::filesystem::path> entries;
  for (const auto& e : std::filesystem::directory_iterator(dir.file("cache")))
    entries.push_back(e.path());
  ASSERT_EQ(entries.size(), 1u);
  EXPECT_EQ(entries[0].extension(), ".mesh");
  const std::string written = test::readText(entries[0].string());
  const auto second = loadMeshObstacle(spec, &cache);  // read back
  expectSameAnswers(*uncached, *second);
  expectSameAnswers(*first, *second);

  // A corrupt entry is rebuilt (the same answers) and replaced.
  std::string bad = written;
  bad[bad.size() / 2] = static_cast<char>(bad[bad.size() / 2] ^ 1);
  std::ofstream(entries[0], std::ios::binary | std::ios::trunc) << bad;
  const auto rebuilt = loadMeshObstacle(spec, &cache);
  expectSameAnswers(*uncached, *rebuilt);
  EXPECT_EQ(test::readText(entries[0].string()), written);

  // Another scale is another entry.
  spec.file()->scale = 2.0;
  const auto scaled = loadMeshObstacle(spec, &cache);
  EXPECT_NEAR(scaled->bounds().max.x(), 2.0 * uncached->bounds().max.x(), 1e-12);
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.file("cache")),
                          std::filesystem::directory_iterator()),
            2);
}

}  // namespace
}  // namespace cannula::geometry
