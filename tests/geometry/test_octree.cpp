// OctoMap obstacles against analytic references: the exact distance of the
// voxel set (axis-aligned cubes) and the distance of the ball it voxelises.
#include <fcl/geometry/octree/octree.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/narrowphase/distance.h>
#include <gtest/gtest.h>
#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <thread>
#include <vector>

#include "cannula/core/error.h"
#include "cannula/core/units.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/octree_obstacle.h"
#include "octree_test_util.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

using test::Ball;
using test::Voxel;
using test::VoxelGrid;

using test::octomapSpec;

Eigen::Matrix4d rigidWithScale(double scale) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X.topLeftCorner<3, 3>() =
      scale * Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  X.topRightCorner<3, 1>() = Eigen::Vector3d(5, -3, 2);
  return X;
}

std::string loadError(const ObstacleSpec& spec) {
  try {
    loadObstacle(spec);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

// A ball of radius 2 map units at resolution 0.25 (8 voxels), voxel centres
// inside it occupied; free cells marked on the side x < centre only, so the
// other half of the boundary faces unknown space (which counts as free).
class OctreeBall : public ::testing::Test {
 protected:
  static constexpr double kRes = 0.25;
  static inline const Ball kBall{{0.3, -0.7, 1.1}, 2.0};

  static void SetUpTestSuite() {
    dir_ = new test::TempDir;
    octomap::OcTree tree(kRes);
    grid_ = new VoxelGrid(test::voxelise(tree, {kBall}, test::Voxelise::kCenterInside, 2));
    std::vector<Voxel> marked_free;
    for (const Voxel& v : grid_->free)
      if (v.center.x() < kBall.center.x()) marked_free.push_back(v);
    test::fill(tree, grid_->occupied, marked_free);
    ASSERT_TRUE(tree.writeBinary(dir_->file("ball.bt")));
    ASSERT_TRUE(tree.write(dir_->file("ball.ot")));
  }
  static void TearDownTestSuite() {
    delete grid_;
    delete dir_;
  }

  // Sample points in the map frame: |p - c| in [r0, r1] map units.
  static std::vector<Eigen::Vector3d> shell(double r0, double r1, int n, unsigned seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> g;
    std::uniform_real_distribution<double> u(r0, r1);
    std::vector<Eigen::Vector3d> points;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d dir = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
      points.push_back(kBall.center + u(rng) * dir);
    }
    return points;
  }

  static inline test::TempDir* dir_ = nullptr;
  static inline VoxelGrid* grid_ = nullptr;
};

struct Case {
  const char* file;
  const char* file_units;
  const char* scene_units;
  double transform_scale;  // 0: identity transform
};

class OctreeBallCases : public OctreeBall, public ::testing::WithParamInterface<Case> {};

// The voxel set V lies between the balls of radius r -+ h sqrt(3)/2 (h the
// resolution), so its signed distance is within h sqrt(3)/2 of the ball's,
// outside, near and inside alike.
TEST_P(OctreeBallCases, MatchesVoxelSetExactlyAndSphereWithinDiscretisation) {
  const Case c = GetParam();
  const double file_scale = *unitInCentimetres(c.file_units) / *unitInCentimetres(c.scene_units);
  const Eigen::Matrix4d X =
      c.transform_scale > 0 ? rigidWithScale(c.transform_scale) : Eigen::Matrix4d::Identity();
  const double s = file_scale * (c.transform_scale > 0 ? c.transform_scale : 1.0);
  const auto obstacle = loadObstacle(octomapSpec(dir_->file(c.file), file_scale, X));
  EXPECT_EQ(obstacle->type(), "octomap");
  const auto& octree = dynamic_cast<const OctreeObstacle&>(*obstacle);
  EXPECT_NEAR(octree.resolution(), s * kRes, 1e-12 * s);
  // Pruning merged the interior into coarser cubes: several depths are exercised.
  EXPECT_LT(octree.occupiedLeafCount(), grid_->occupied.size() / 2);

  const double bound = kRes * std::sqrt(3.0) / 2;
  const double r = kBall.radius;
  struct Band {
    double r0, r1;
  };
  int n_inside = 0, n_outside = 0;
  for (const Band band :
       {Band{r + 2 * kRes, 3 * r}, Band{r - 2 * kRes, r + 2 * kRes}, Band{0.0, r - 2 * kRes}}) {
    for (const Eigen::Vector3d& p_M : shell(band.r0, band.r1, 50, 11)) {
      const Eigen::Vector3d p_W =
          file_scale * (X.topLeftCorner<3, 3>() * p_M) + X.topRightCorner<3, 1>();
      const double reference = test::voxelSignedDistance(*grid_, p_M);
      const double d = obstacle->signedDistance(p_W);
      (reference < 0 ? n_inside : n_outside)++;
      EXPECT_NEAR(d, s * reference, 1e-9 * s) << p_M.transpose();
      EXPECT_NEAR(d, s * ((p_M - kBall.center).norm() - r), s * bound + 1e-9 * s);
      const DistanceResult full = obstacle->distance(p_W);
      EXPECT_EQ(full.distance, d);
      ASSERT_TRUE(full.has_nearest);
      EXPECT_NEAR((full.nearest_W - p_W).norm(), std::abs(d), 1e-9 * s);
      EXPECT_NEAR(obstacle->signedDistance(full.nearest_W), 0.0, 1e-9 * s);
      if (std::abs(d) > 1e-9 * s) {
        EXPECT_NEAR(full.gradient_W.norm(), 1.0, 1e-9);
        const Eigen::Vector3d along = (d > 0 ? 1.0 : -1.0) * (p_W - full.nearest_W).normalized();
        EXPECT_NEAR((full.gradient_W - along).norm(), 0.0, 1e-9);
      }
    }
  }
  EXPECT_GE(n_inside, 50);
  EXPECT_GE(n_outside, 50);
}

INSTANTIATE_TEST_SUITE_P(
    FormatsUnitsTransforms, OctreeBallCases,
    ::testing::Values(Case{"ball.bt", "mm", "mm", 0}, Case{"ball.ot", "mm", "mm", 0},
                      Case{"ball.bt", "m", "mm", 0}, Case{"ball.ot", "m", "mm", 0},
                      Case{"ball.bt", "cm", "mm", 2.0}, Case{"ball.ot", "cm", "mm", 2.0},
                      Case{"ball.bt", "m", "cm", 1.0}, Case{"ball.ot", "m", "cm", 1.0}));

// FCL's octree against a zero-radius sphere, on the same file, as a second
// reference: it agrees outside and answers -1 (no depth) inside.
TEST_F(OctreeBall, AgreesWithFclOctreeDistance) {
  auto map = std::make_shared<octomap::OcTree>(kRes);
  ASSERT_TRUE(map->readBinary(dir_->file("ball.bt")));
  map->updateInnerOccupancy();  // FCL prunes on inner values
  const fcl::OcTreed fcl_tree(map);
  const fcl::Sphered point(0.0);
  const auto obstacle = loadObstacle(octomapSpec(dir_->file("ball.bt")));
  int outside = 0;
  for (const Eigen::Vector3d& p : shell(0.0, 3 * kBall.radius, 300, 21)) {
    fcl::DistanceRequestd request;
    fcl::DistanceResultd result;  // fresh per query: FCL only ever lowers it
    fcl::Transform3d X_MS = fcl::Transform3d::Identity();
    X_MS.translation() = p;
    fcl::distance(&fcl_tree, fcl::Transform3d::Identity(), &point, X_MS, request, result);
    const double d = obstacle->signedDistance(p);
    if (d > 0) {
      ++outside;
      EXPECT_NEAR(d, result.min_distance, 1e-9) << p.transpose();
    } else {
      EXPECT_EQ(result.min_distance, -1.0) << p.transpose();
    }
  }
  EXPECT_GE(outside, 100);
}

TEST_F(OctreeBall, LoadingPrintsNothing) {
  // OctoMap's file readers chat on stderr; the command line promises one line.
  for (const char* file : {"ball.bt", "ball.ot"}) {
    ::testing::internal::CaptureStderr();
    ::testing::internal::CaptureStdout();
    loadObstacle(octomapSpec(dir_->file(file)));
    EXPECT_EQ(::testing::internal::GetCapturedStdout(), "") << file;
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "") << file;
  }
}

TEST_F(OctreeBall, BoundsAreTheOccupiedCubes) {
  const auto obstacle = loadObstacle(octomapSpec(dir_->file("ball.bt")));
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (const Voxel& v : grid_->occupied) {
    lo = lo.cwiseMin(v.center - Eigen::Vector3d::Constant(kRes / 2));
    hi = hi.cwiseMax(v.center + Eigen::Vector3d::Constant(kRes / 2));
  }
  EXPECT_NEAR((obstacle->bounds().min - lo).norm(), 0.0, 1e-12);
  EXPECT_NEAR((obstacle->bounds().max - hi).norm(), 0.0, 1e-12);
}

TEST_F(OctreeBall, SignedDistanceIsOneLipschitz) {
  const auto obstacle = loadObstacle(octomapSpec(dir_->file("ball.ot"), 10.0, rigidWithScale(1.0)));
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-40, 40), step(-3, 3);
  const Eigen::Vector3d c_W = obstacle->bounds().min / 2 + obstacle->bounds().max / 2;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d p = c_W + Eigen::Vector3d(u(rng), u(rng), u(rng));
    const Eigen::Vector3d q = p + Eigen::Vector3d(step(rng), step(rng), step(rng));
    EXPECT_LE(std::abs(obstacle->signedDistance(p) - obstacle->signedDistance(q)),
              (p - q).norm() * (1 + 1e-12));
  }
}

TEST_F(OctreeBall, ThreadsGetExactlyTheSerialAnswers) {
  const auto obstacle = loadObstacle(octomapSpec(dir_->file("ball.bt"), 1.0, rigidWithScale(1.0)));
  std::vector<Eigen::Vector3d> points;
  for (unsigned seed = 0; seed < 3; ++seed)
    for (const Eigen::Vector3d& p_M : shell(0.0, 3 * kBall.radius, 400, seed))
      points.push_back(rigidWithScale(1.0).topLeftCorner<3, 3>() * p_M + Eigen::Vector3d(5, -3, 2));
  std::vector<double> serial;
  for (const Eigen::Vector3d& p : points) serial.push_back(obstacle->distance(p).distance);
  constexpr int kThreads = 4;
  std::vector<std::vector<double>> answers(kThreads, std::vector<double>(points.size()));
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      // Each thread walks the points from its own offset, so queries overlap in time.
      for (std::size_t k = 0; k < points.size(); ++k) {
        const std::size_t i = (k + t * points.size() / kThreads) % points.size();
        answers[t][i] =
            (k % 2) ? obstacle->signedDistance(points[i]) : obstacle->distance(points[i]).distance;
      }
    });
  for (std::thread& t : threads) t.join();
  for (int t = 0; t < kThreads; ++t) EXPECT_EQ(answers[t], serial) << "thread " << t;
}

// One occupied finest voxel, [0.3,0.4] x [-0.2,-0.1] x [0.5,0.6] at resolution
// 0.1: distances by hand, in face, edge and corner regions and inside.
class OctreeSingleVoxel : public ::testing::Test {
 protected:
  void SetUp() override {
    octomap::OcTree tree(0.1);
    const octomap::OcTreeKey key(32768 + 3, 32768 - 2, 32768 + 5);
    tree.updateNode(key, true);
    ASSERT_NEAR(tree.keyToCoord(key[0]), 0.35, 1e-15);
    ASSERT_TRUE(tree.writeBinary(dir_.file("voxel.bt")));
  }
  test::TempDir dir_;
};

TEST_F(OctreeSingleVoxel, AnalyticBoxDistances) {
  const auto obstacle = loadObstacle(octomapSpec(dir_.file("voxel.bt")));
  struct Probe {
    Eigen::Vector3d p;
    double expected;
  };
  const Probe probes[] = {
      {{0.35, -0.15, 0.9}, 0.3},                 // face
      {{0.35, -0.15, 0.2}, 0.3},                 // opposite face
      {{0.6, 0.2, 0.55}, std::hypot(0.2, 0.3)},  // edge
      {{0.0, -0.5, 0.2}, std::sqrt(3 * 0.09)},   // corner
      {{0.4, -0.15, 0.55}, 0.0},                 // on a face
      {{0.36, -0.14, 0.58}, -0.02},              // inside, nearest face z = 0.6
      {{0.35, -0.15, 0.55}, -0.05},              // centre
      {{0.31, -0.16, 0.56}, -0.01},              // inside, nearest face x = 0.3
      {{1e6, 0.0, 0.0}, std::sqrt(std::pow(1e6 - 0.4, 2) + 0.01 + 0.25)},  // far outside the tree
  };
  for (const Probe& probe : probes) {
    EXPECT_NEAR(obstacle->signedDistance(probe.p), probe.expected, 1e-9) << probe.p.transpose();
    const DistanceResult r = obstacle->distance(probe.p);
    EXPECT_NEAR(r.distance, probe.expected, 1e-9);
    EXPECT_NEAR((r.nearest_W - probe.p).norm(), std::abs(probe.expected), 1e-9);
  }
}

TEST_F(OctreeSingleVoxel, GradientMatchesFiniteDifferencesUnderTransform) {
  const Eigen::Matrix4d X = rigidWithScale(3.0);
  const auto obstacle = loadObstacle(octomapSpec(dir_.file("voxel.bt"), 10.0, X));
  const Eigen::Vector3d probes_M[] = {{0.35, -0.15, 0.9},  {0.6, 0.2, 0.55},    {0.0, -0.5, 0.2},
                                      {0.36, -0.14, 0.58}, {0.31, -0.16, 0.56}, {0.8, -0.9, 1.3}};
  for (const Eigen::Vector3d& p_M : probes_M) {
    const Eigen::Vector3d p_W = 10.0 * (X.topLeftCorner<3, 3>() * p_M) + X.topRightCorner<3, 1>();
    const DistanceResult r = obstacle->distance(p_W);
    const double h = 1e-6;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d e = Eigen::Vector3d::Unit(k) * h;
      const double fd =
          (obstacle->signedDistance(p_W + e) - obstacle->signedDistance(p_W - e)) / (2 * h);
      EXPECT_NEAR(r.gradient_W[k], fd, 1e-6) << p_M.transpose();
    }
  }
}

TEST_F(OctreeSingleVoxel, UnknownAndFreeNeighboursAreAlikeFree) {
  // A second map, the voxel's +x neighbour marked free: same distances.
  octomap::OcTree tree(0.1);
  tree.updateNode(octomap::OcTreeKey(32768 + 3, 32768 - 2, 32768 + 5), true);
  tree.updateNode(octomap::OcTreeKey(32768 + 4, 32768 - 2, 32768 + 5), false);
  ASSERT_TRUE(tree.writeBinary(dir_.file("with_free.bt")));
  const auto a = loadObstacle(octomapSpec(dir_.file("voxel.bt")));
  const auto b = loadObstacle(octomapSpec(dir_.file("with_free.bt")));
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(0.39, -0.15, 0.55), Eigen::Vector3d(0.5, -0.15, 0.55)}) {
    EXPECT_NEAR(a->signedDistance(p), b->signedDistance(p), 1e-12);
  }
  EXPECT_NEAR(b->signedDistance({0.39, -0.15, 0.55}), -0.01, 1e-9);
}

// --- bad input ------------------------------------------------------------

class OctreeBadFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    octomap::OcTree tree(0.1);
    tree.updateNode(octomap::point3d(0.05f, 0.05f, 0.05f), true);
    tree.updateNode(octomap::point3d(1.05f, 0.05f, 0.05f), true);
    ASSERT_TRUE(tree.writeBinary(dir_.file("good.bt")));
    ASSERT_TRUE(tree.write(dir_.file("good.ot")));
  }
  std::string bytes(const std::string& name) const { return test::readText(dir_.file(name)); }
  test::TempDir dir_;
};

TEST_F(OctreeBadFiles, GoodFilesLoad) {
  EXPECT_NO_THROW(loadObstacle(octomapSpec(dir_.file("good.bt"))));
  EXPECT_NO_THROW(loadObstacle(octomapSpec(dir_.file("good.ot"))));
}

TEST_F(OctreeBadFiles, MissingFileNamesFileAndKey) {
  const std::string path = dir_.file("missing.bt");
  const std::string e = loadError(octomapSpec(path));
  EXPECT_NE(e.find("scene.json: obstacles[0].file"), std::string::npos) << e;
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("No such file"), std::string::npos) << e;
}

TEST_F(OctreeBadFiles, TruncatedBt) {
  const std::string good = bytes("good.bt");
  const std::string path = dir_.write("cut.bt", good.substr(0, good.size() - 3));
  const std::string e = loadError(octomapSpec(path));
  EXPECT_EQ(e.rfind(path + ": byte ", 0), 0u) << e;
  EXPECT_NE(e.find("truncated"), std::string::npos) << e;
}

TEST_F(OctreeBadFiles, GarbageBtDataIsCaughtBeforeOctomapReadsIt) {
  // All bits set: every child an inner node, forever.
  const std::string path =
      dir_.write("garbage.bt", "# Octomap OcTree binary file\nid OcTree\nsize 99\nres 0.1\ndata\n" +
                                   std::string(4096, '\xff'));
  const std::string e = loadError(octomapSpec(path));
  EXPECT_NE(e.find("below the finest level"), std::string::npos) << e;
}

TEST_F(OctreeBadFiles, SizeMismatchAndBadHeaders) {
  std::string good = bytes("good.bt");
  const std::size_t at = good.find("size ");
  const std::size_t eol = good.find('\n', at);
  std::string wrong = good;
  wrong.replace(at, eol - at, "size 7");
  EXPECT_NE(loadError(octomapSpec(dir_.write("size.bt", wrong))).find("size says 7 nodes"),
            std::string::npos);
  EXPECT_NE(
      loadError(octomapSpec(dir_.write("text.bt", "hello\n"))).find("line 1: not an OctoMap file"),
      std::string::npos);
  EXPECT_NE(loadError(octomapSpec(dir_.write("empty.bt", ""))).find("not an OctoMap file"),
            std::string::npos);
  EXPECT_NE(
      loadError(octomapSpec(dir_.write("nodata.bt", "# Octomap OcTree binary file\nid OcTree\n")))
          .find("before its \"data\" line"),
      std::string::npos);
  EXPECT_NE(
      loadError(octomapSpec(dir_.write(
                    "res.bt", "# Octomap OcTree binary file\nid OcTree\nsize 1\nres -2\ndata\n")))
          .find("res must be a positive number"),
      std::string::npos);
}

TEST_F(OctreeBadFiles, TruncatedOt) {
  const std::string good = bytes("good.ot");
  const std::string path = dir_.write("cut.ot", good.substr(0, good.size() - 2));
  EXPECT_NE(loadError(octomapSpec(path)).find("truncated"), std::string::npos);
}

TEST_F(OctreeBadFiles, OtherTreeTypeIsRejected) {
  octomap::ColorOcTree color(0.1);
  color.updateNode(octomap::point3d(0.05f, 0.05f, 0.05f), true);
  ASSERT_TRUE(color.write(dir_.file("color.ot")));
  const std::string e = loadError(octomapSpec(dir_.file("color.ot")));
  EXPECT_NE(e.find("ColorOcTree, expected an OcTree"), std::string::npos) << e;
}

TEST_F(OctreeBadFiles, MapWithoutOccupiedCells) {
  octomap::OcTree tree(0.1);
  tree.updateNode(octomap::point3d(0.05f, 0.05f, 0.05f), false);
  ASSERT_TRUE(tree.writeBinary(dir_.file("free.bt")));
  EXPECT_NE(loadError(octomapSpec(dir_.file("free.bt"))).find("no occupied cell"),
            std::string::npos);
}

TEST_F(OctreeBadFiles, NonUniformScaleOrShearNamesTheTransformKey) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X(0, 0) = 2.0;
  EXPECT_NE(loadError(octomapSpec(dir_.file("good.bt"), 1.0, X))
                .find("scene.json: obstacles[0].transform: "),
            std::string::npos);
  X = Eigen::Matrix4d::Identity();
  X(0, 1) = 0.5;
  EXPECT_NE(loadError(octomapSpec(dir_.file("good.bt"), 1.0, X)).find("obstacles[0].transform"),
            std::string::npos);
  // A reflection with uniform scale is an exact similarity.
  X = Eigen::Matrix4d::Identity();
  X(2, 2) = -1.0;
  EXPECT_NO_THROW(loadObstacle(octomapSpec(dir_.file("good.bt"), 1.0, X)));
}

TEST_F(OctreeBadFiles, FolderInsteadOfFile) {
  EXPECT_NE(loadError(octomapSpec(dir_.path().string())).find("is a folder"), std::string::npos);
}

TEST_F(OctreeBadFiles, UnreadablePermissions) {
  const std::string path = dir_.file("good.bt");
  ASSERT_EQ(chmod(path.c_str(), 0), 0);
  std::string e;
  if (geteuid() != 0) {
    e = loadError(octomapSpec(path));
  } else {
    // Root reads whatever the permission bits say: load as user nobody in a child.
    int out[2];
    ASSERT_EQ(pipe(out), 0);
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      close(out[0]);
      if (setgid(65534) != 0 || setuid(65534) != 0) _exit(3);
      const std::string message = loadError(octomapSpec(path));
      if (write(out[1], message.data(), message.size()) < 0) _exit(4);
      _exit(0);
    }
    close(out[1]);
    char buf[512];
    ssize_t n;
    while ((n = read(out[0], buf, sizeof buf)) > 0) e.append(buf, static_cast<std::size_t>(n));
    close(out[0]);
    int status = 0;
    waitpid(child, &status, 0);
    if (WIFEXITED(status) && WEXITSTATUS(status) == 3)
      GTEST_SKIP() << "cannot drop root privileges";
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  }
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("Permission denied"), std::string::npos) << e;
}

}  // namespace
}  // namespace cannula::geometry
