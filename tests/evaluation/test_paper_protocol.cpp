// The paper's protocol generator: determinism, the paper's numbers, targets
// outside obstacles, scenes that load.
#include <gtest/gtest.h>

#include <filesystem>

#include "cannula/evaluation/paper_protocol.h"
#include "cannula/io/plan_io.h"
#include "cannula/io/scene.h"
#include "test_util.h"

namespace cannula::evaluation {
namespace {

PaperProtocolOptions options(std::uint64_t seed, int targets) {
  PaperProtocolOptions o;
  o.seed = seed;
  o.targets = targets;
  return o;
}

TEST(PaperProtocol, SameSeedSameScenesOtherSeedOthers) {
  const auto a = paperEnvironments(options(5, 20));
  const auto b = paperEnvironments(options(5, 20));
  const auto c = paperEnvironments(options(6, 20));
  ASSERT_EQ(a.size(), 5u);
  for (std::size_t e = 0; e < a.size(); ++e) {
    EXPECT_EQ(paperSceneJson(a[e], options(5, 20)), paperSceneJson(b[e], options(5, 20)));
    EXPECT_NE((a[e].centers[0] - c[e].centers[0]).norm(), 0.0);
  }
  // Environments differ from each other.
  EXPECT_NE((a[0].centers[0] - a[1].centers[0]).norm(), 0.0);
}

TEST(PaperProtocol, FewerTargetsOrEnvironmentsArePrefixes) {
  const auto big = paperEnvironments(options(2, 30));
  PaperProtocolOptions o = options(2, 4);
  o.environments = 2;
  const auto small = paperEnvironments(o);
  ASSERT_EQ(small.size(), 2u);
  for (std::size_t e = 0; e < 2; ++e) {
    EXPECT_EQ(small[e].name, big[e].name);
    for (std::size_t t = 0; t < 4; ++t) EXPECT_EQ(small[e].targets[t], big[e].targets[t]);
  }
}

TEST(PaperProtocol, SpheresAndTargetsFollowTheProtocol) {
  const Eigen::Vector3d start(10, 10, 0);
  int rejected = 0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    for (const PaperEnvironment& env : paperEnvironments(options(seed, 100))) {
      ASSERT_EQ(env.centers.size(), 6u);
      for (std::size_t s = 0; s < 6; ++s) {
        EXPECT_GE(env.radii[s], kPaperRadiusMin);
        EXPECT_LE(env.radii[s], kPaperRadiusMax);
        EXPECT_GE((env.centers[s] - start).norm() - env.radii[s], kPaperStartKeepOut);
        EXPECT_TRUE((env.centers[s].array() - env.radii[s] >= 0).all());  // inside the cube
        EXPECT_TRUE((env.centers[s].array() + env.radii[s] <= kPaperCube).all());
      }
      ASSERT_EQ(env.targets.size(), 100u);
      for (const Eigen::Vector3d& t : env.targets) {
        EXPECT_TRUE((t.array() >= env.box_min.array()).all() &&
                    (t.array() <= env.box_max.array()).all());
        for (std::size_t s = 0; s < 6; ++s) EXPECT_GT((t - env.centers[s]).norm(), env.radii[s]);
      }
      rejected += env.rejected;
    }
  }
  // Boxes overlap spheres often enough that rejection happens at all.
  EXPECT_GT(rejected, 0);
}

TEST(PaperProtocol, WritesScenesThatLoadAndAManifest) {
  test::TempDir dir;
  PaperProtocolOptions o = options(1, 7);
  o.environments = 3;
  const auto files = writePaperProtocol(o, dir.file("out"));
  ASSERT_EQ(files.size(), 4u);
  EXPECT_EQ(readFile(dir.file("out/manifest.txt")).substr(0, 1), "#");
  const auto envs = paperEnvironments(o);
  for (int e = 0; e < 3; ++e) {
    const io::Scene s = io::loadScene(files[e]);
    EXPECT_EQ(s.name, envs[e].name);
    EXPECT_EQ(s.units, "cm");
    ASSERT_EQ(s.tubes.size(), 3u);
    EXPECT_NEAR(s.tubes[0].curvature, 1.0 / 10.0, 1e-15);
    EXPECT_NEAR(s.tubes[1].curvature, 1.0 / 5.0, 1e-15);
    EXPECT_NEAR(s.tubes[2].curvature, 1.0 / 2.0, 1e-15);
    EXPECT_EQ(s.obstacles.size(), 6u);
    ASSERT_EQ(s.targets.size(), 7u);
    EXPECT_NEAR((s.targets[3] - envs[e].targets[3]).norm(), 0.0, 1e-12);
    EXPECT_NEAR(s.planner.tolerance, 0.3, 1e-15);
    EXPECT_EQ(s.planner.restarts, 10);
  }
}

}  // namespace
}  // namespace cannula::evaluation
