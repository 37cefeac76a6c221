// evaluation/bench.h: statistics, one bench group end to end (tiny), the
// scaling scenes (sphere counts, triangulated spheres against the analytic
// ones, tube sets) and the text/JSON reports. No test looks at a time value.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>

#include "cannula/core/error.h"
#include "cannula/core/math.h"
#include "cannula/evaluation/bench.h"
#include "cannula/evaluation/problem.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/io/scene.h"
#include "test_util.h"

namespace {

using namespace cannula;
using evaluation::BenchTarget;

BenchTarget target(double time_s, bool success, double cost, bool limit = false) {
  BenchTarget t;
  t.time_s = time_s;
  t.success = success;
  t.cost = cost;
  t.limit_hit = limit;
  return t;
}

TEST(BenchStats, MedianMeanAndCostOverSuccessesOnly) {
  const std::vector<BenchTarget> ts = {target(3.0, true, 5.0), target(1.0, false, 100.0),
                                       target(2.0, true, 7.0), target(10.0, false, 1.0, true),
                                       target(4.0, true, 6.0), target(10.0, true, 6.5, true)};
  const evaluation::BenchStats s = evaluation::benchStats(ts);
  EXPECT_EQ(s.targets, 6u);
  EXPECT_EQ(s.successes, 4u);
  EXPECT_EQ(s.limit_hits, 2u);
  EXPECT_EQ(s.limit_failures, 1u);
  EXPECT_NEAR(s.success_rate, 4.0 / 6.0, 1e-15);
  EXPECT_NEAR(s.median_s, 3.5, 1e-15);  // 1 2 3 4 10 10
  EXPECT_NEAR(s.mean_s, 5.0, 1e-15);
  EXPECT_NEAR(s.min_s, 1.0, 1e-15);
  EXPECT_NEAR(s.max_s, 10.0, 1e-15);
  EXPECT_NEAR(s.median_cost, 6.25, 1e-15);  // 5 6 6.5 7; failed plans' costs (100, 1) left out
}

TEST(BenchStats, EvenCountsEmptyAndNoSuccess) {
  EXPECT_NEAR(evaluation::median({4.0, 1.0, 3.0, 2.0}), 2.5, 1e-15);
  EXPECT_TRUE(std::isnan(evaluation::median({})));
  const evaluation::BenchStats s = evaluation::benchStats({target(1.0, false, 2.0)});
  EXPECT_EQ(s.successes, 0u);
  EXPECT_NEAR(s.success_rate, 0.0, 0.0);
  EXPECT_TRUE(std::isnan(s.median_cost));
  const evaluation::BenchStats none = evaluation::benchStats({});
  EXPECT_EQ(none.targets, 0u);
  EXPECT_TRUE(std::isnan(none.median_s));
}

TEST(BenchRatios, QuotientsAndUndefinedCases) {
  evaluation::BenchStats a, b;
  a.median_s = 0.002;
  a.mean_s = 0.003;
  a.median_cost = 1.5;
  b.median_s = 0.4;
  b.mean_s = 0.5;
  b.median_cost = 2.0;
  const evaluation::BenchRatios q = evaluation::benchRatios(a, b);
  EXPECT_NEAR(q.median_time, 0.005, 1e-15);
  EXPECT_NEAR(q.mean_time, 0.006, 1e-15);
  EXPECT_NEAR(q.median_cost, 0.75, 1e-15);
  b.median_cost = std::nan("");
  b.mean_s = 0.0;
  const evaluation::BenchRatios u = evaluation::benchRatios(a, b);
  EXPECT_TRUE(std::isnan(u.median_cost));
  EXPECT_TRUE(std::isnan(u.mean_time));
}

// One environment, two targets: the default method on both, the paper's on
// the first only (with a time limit), as `cannula bench` runs anatomy scenes.
class BenchGroupRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    evaluation::PaperProtocolOptions o;
    o.seed = 3;
    o.environments = 1;
    o.targets = 2;
    group_ = new evaluation::BenchGroup(evaluation::runBenchGroup(
        "tiny", "protocol", evaluation::paperProtocolScenes(o),
        {{planner::Method::kSqp, 0, std::nullopt}, {planner::Method::kPaper, 1, 120.0}}));
  }
  static void TearDownTestSuite() { delete group_; }
  static evaluation::BenchGroup* group_;
};
evaluation::BenchGroup* BenchGroupRun::group_ = nullptr;

TEST_F(BenchGroupRun, RecordsEveryTargetAndCountsHonestly) {
  const evaluation::BenchGroup& g = *group_;
  ASSERT_EQ(g.methods.size(), 2u);
  ASSERT_EQ(g.scene_names.size(), 1u);
  EXPECT_EQ(g.scene_names[0], "paper-a");
  EXPECT_EQ(g.scene_targets[0], 2u);
  EXPECT_EQ(g.obstacles, 6u);
  EXPECT_EQ(g.tubes, 3u);
  const std::size_t expected_targets[] = {2, 1};
  for (std::size_t m = 0; m < 2; ++m) {
    const evaluation::BenchMethodRun& run = g.methods[m];
    ASSERT_EQ(run.targets.size(), expected_targets[m]);
    ASSERT_EQ(run.setup_s.size(), 1u);
    ASSERT_EQ(run.setup_peak_mib.size(), 1u);
    ASSERT_EQ(run.fields.size(), 1u);
    EXPECT_TRUE(run.fields[0].empty());  // analytic spheres need no distance field
    EXPECT_GE(run.setup_s[0], 0.0);
    std::size_t successes = 0;
    for (std::size_t k = 0; k < run.targets.size(); ++k) {
      const BenchTarget& t = run.targets[k];
      EXPECT_EQ(t.scene, 0u);
      EXPECT_EQ(t.target, k);
      EXPECT_GT(t.time_s, 0.0);
      EXPECT_EQ(t.success, t.reason.empty()) << t.reason;
      if (t.success) {
        EXPECT_TRUE(std::isfinite(t.cost));
      }
      successes += t.success ? 1 : 0;
    }
    const evaluation::BenchStats& s = run.stats;
    EXPECT_EQ(s.targets, run.targets.size());
    EXPECT_EQ(s.successes, successes);
    EXPECT_GE(s.median_s, s.min_s);
    EXPECT_LE(s.median_s, s.max_s);
    EXPECT_GE(s.mean_s, s.min_s);
    EXPECT_LE(s.mean_s, s.max_s);
  }
  EXPECT_EQ(g.methods[0].spec.method, planner::Method::kSqp);
  EXPECT_EQ(g.methods[1].spec.method, planner::Method::kPaper);
  // Paired: the default method's stats over the one target the paper ran.
  const evaluation::BenchStats paired = evaluation::pairedStats(g.methods[0], g.methods[1]);
  EXPECT_EQ(paired.targets, 1u);
  EXPECT_NEAR(paired.median_s, g.methods[0].targets[0].time_s, 1e-15);
}

TEST_F(BenchGroupRun, ThePlannedResultsMatchAPlainPlannerRun) {
  // Same scene, method and seed through loadProblem's path: the same
  // statuses and costs (planning is deterministic; only times differ).
  evaluation::PaperProtocolOptions o;
  o.seed = 3;
  o.environments = 1;
  o.targets = 2;
  const auto scenes = evaluation::paperProtocolScenes(o);
  io::Scene scene = io::parseScene(scenes[0].text, scenes[0].path);
  scene.planner.method = planner::Method::kSqp;
  scene.planner.threads = 1;
  const std::vector<Eigen::Vector3d> targets = io::batchTargets(scene);
  const evaluation::Problem problem(std::move(scene));
  for (std::size_t k = 0; k < 2; ++k) {
    const planner::PlanResult r = problem.planner.plan(targets[k]);
    EXPECT_EQ(r.success(), group_->methods[0].targets[k].success);
    if (r.success()) {
      EXPECT_NEAR(r.cost, group_->methods[0].targets[k].cost, 1e-9 * r.cost);
    }
  }
}

// Parses the text table: row label -> columns after the label.
std::map<std::string, std::vector<std::string>> tableRows(const std::string& text) {
  std::map<std::string, std::vector<std::string>> rows;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    std::istringstream ls(line);
    std::string label;
    ls >> label;
    // The first row of each method (not "sqp (same targets)").
    if ((label != "sqp" && label != "paper") || rows.count(label) != 0) continue;
    std::vector<std::string> cols;
    for (std::string c; ls >> c;) cols.push_back(c);
    rows[label] = cols;
  }
  return rows;
}

TEST_F(BenchGroupRun, TextAndJsonAgree) {
  const std::string text = evaluation::benchText({*group_}, planner::Method::kSqp);
  const nlohmann::json j =
      nlohmann::json::parse(evaluation::benchJson({*group_}, planner::Method::kSqp));
  const auto rows = tableRows(text);
  // sqp ran 2 targets and paper 1: the table adds "sqp (same targets)".
  EXPECT_NE(text.find("sqp (same targets)"), std::string::npos) << text;
  ASSERT_EQ(j["groups"].size(), 1u);
  const auto& methods = j["groups"][0]["methods"];
  ASSERT_EQ(methods.size(), 2u);
  for (const auto& m : methods) {
    const std::string name = m["method"];
    ASSERT_EQ(rows.count(name), 1u) << text;
    const std::vector<std::string>& cols = rows.at(name);
    ASSERT_EQ(cols.size(), 7u);
    const auto& s = m["stats"];
    EXPECT_EQ(std::stoul(cols[0]), s["targets"].get<std::size_t>());
    EXPECT_EQ(std::stoul(cols[1]), s["successes"].get<std::size_t>());
    EXPECT_EQ(std::stoul(cols[3]), s["limit_hits"].get<std::size_t>());
    const double median_ms = s["median_ms"];
    EXPECT_NEAR(std::stod(cols[4]), median_ms, 1e-3 * median_ms);  // printed to 4 digits
    EXPECT_EQ(m["targets"].size(), s["targets"].get<std::size_t>());
  }
  // The ratio JSON is the paired numerator over the paper's stats.
  const auto& ratio = j["groups"][0]["ratio"];
  EXPECT_EQ(ratio["numerator_stats"]["targets"], 1);
  const double num = ratio["numerator_stats"]["median_ms"];
  const double den = methods[1]["stats"]["median_ms"];
  EXPECT_NEAR(ratio["median_time"].get<double>(), num / den, 1e-12 * num / den);
}

TEST(ScaledEnvironment, SixSpheresIsThePaperProtocol) {
  evaluation::PaperProtocolOptions o;
  o.seed = 11;
  o.environments = 3;
  o.targets = 7;
  const auto paper = evaluation::paperEnvironments(o);
  for (int e = 0; e < 3; ++e) {
    const evaluation::PaperEnvironment s = evaluation::scaledPaperEnvironment(11, e, 6, 7);
    ASSERT_EQ(s.centers.size(), paper[e].centers.size());
    for (std::size_t i = 0; i < s.centers.size(); ++i) {
      EXPECT_EQ(s.centers[i], paper[e].centers[i]);
      EXPECT_EQ(s.radii[i], paper[e].radii[i]);
    }
    ASSERT_EQ(s.targets.size(), paper[e].targets.size());
    for (std::size_t k = 0; k < s.targets.size(); ++k) EXPECT_EQ(s.targets[k], paper[e].targets[k]);
    EXPECT_EQ(s.box_min, paper[e].box_min);
  }
}

TEST(ScaledEnvironment, ManySpheresShrinkAndTargetsStayOutside) {
  for (int n : {60, 600}) {
    const evaluation::PaperEnvironment env = evaluation::scaledPaperEnvironment(2, 0, n, 20);
    ASSERT_EQ(env.centers.size(), static_cast<std::size_t>(n));
    const double scale = std::cbrt(6.0 / n);
    double volume = 0.0;
    for (std::size_t i = 0; i < env.centers.size(); ++i) {
      EXPECT_GE(env.radii[i], scale * evaluation::kPaperRadiusMin - 1e-4);
      EXPECT_LE(env.radii[i], scale * evaluation::kPaperRadiusMax + 1e-4);
      EXPECT_GE((env.centers[i] - Eigen::Vector3d(10, 10, 0)).norm() - env.radii[i],
                evaluation::kPaperStartKeepOut);
      volume += std::pow(env.radii[i], 3);
    }
    // Expected sum of r^3 for n spheres is 6 * E[r_paper^3] whatever n;
    // E[r^3] for r uniform in [1, 2.5] is (2.5^4 - 1) / (4 * 1.5).
    const double expected = 6.0 * (std::pow(2.5, 4) - 1.0) / 6.0;
    EXPECT_NEAR(volume, expected, 0.35 * expected) << n;
    ASSERT_EQ(env.targets.size(), 20u);
    for (const Eigen::Vector3d& t : env.targets)
      for (std::size_t i = 0; i < env.centers.size(); ++i)
        EXPECT_GT((t - env.centers[i]).norm(), env.radii[i]);
  }
}

TEST(ScalingScenes, MeshSpheresAgreeWithTheAnalyticSpheres) {
  test::TempDir dir;
  evaluation::ScalingOptions o;
  o.seed = 5;
  o.environments = 1;
  o.targets = 3;
  long triangles = 0;
  const auto mesh_scenes =
      evaluation::scalingScenes("triangles", 20000, o, dir.path().string(), &triangles);
  EXPECT_EQ(triangles, 6L * 4 * 29 * 28);
  ASSERT_EQ(mesh_scenes.size(), 1u);
  // The STL reads back (through assimp) with every triangle.
  const geometry::TriangleMesh stl =
      geometry::readMeshFile(dir.file("triangles20000-a-sphere-1.stl"));
  EXPECT_EQ(stl.triangles.size(), static_cast<std::size_t>(4 * 29 * 28));

  const auto meshes = evaluation::loadProblem(mesh_scenes[0].path);
  const auto spheres = evaluation::scalingScenes("spheres", 6, o, dir.path().string());
  const auto analytic = evaluation::loadProblem(spheres[0].path);
  ASSERT_EQ(meshes->obstacles.size(), 6u);
  ASSERT_EQ(analytic->obstacles.size(), 6u);
  EXPECT_EQ(io::batchTargets(meshes->scene), io::batchTargets(analytic->scene));
  // Vertices on the sphere: the mesh lies inside it, at most the sagitta
  // r (1 - cos(pi / rings)) inward (plus float rounding), so its signed
  // distance is the sphere's plus [0, sagitta].
  const evaluation::PaperEnvironment env = evaluation::scaledPaperEnvironment(5, 0, 6, 3);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (std::size_t s = 0; s < 6; ++s) {
    const double sagitta = env.radii[s] * (1.0 - std::cos(kPi / 29));
    for (int k = 0; k < 20; ++k) {
      const Eigen::Vector3d dirn = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
      const double offset = 0.5 * (k - 10) * env.radii[s] / 10.0 + (k == 10 ? 0.3 : 0.0);
      const Eigen::Vector3d p = env.centers[s] + (env.radii[s] + offset) * dirn;
      const double exact = analytic->obstacles[s].signedDistance(p);
      EXPECT_NEAR(exact, offset, 1e-9);
      const double mesh = meshes->obstacles[s].signedDistance(p);
      EXPECT_GE(mesh, exact - 1e-5) << "sphere " << s << " point " << k;
      EXPECT_LE(mesh, exact + sagitta + 1e-5) << "sphere " << s << " point " << k;
    }
  }
}

TEST(ScalingScenes, TubeRowsAndBadDimensions) {
  test::TempDir dir;
  evaluation::ScalingOptions o;
  o.environments = 2;
  o.targets = 2;
  const auto five = evaluation::scalingScenes("tubes", 5, o, dir.path().string());
  ASSERT_EQ(five.size(), 2u);
  const io::Scene s = io::loadScene(five[1].path);
  ASSERT_EQ(s.tubes.size(), 5u);
  const std::vector<double> radii = evaluation::scalingTubeRadii(5);
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_NEAR(s.tubes[i].radiusOfCurvature(), radii[i], 1e-12);
    EXPECT_NEAR(s.tubes[i].max_length, evaluation::kPaperMaxLength, 1e-12);
  }
  EXPECT_EQ(s.obstacles.size(), 6u);
  EXPECT_THROW(evaluation::scalingScenes("wheels", 3, o, dir.path().string()), InputError);
  EXPECT_THROW(evaluation::scalingScenes("tubes", 4, o, dir.path().string()), InputError);
}

}  // namespace

namespace {

// The physical variant of the protocol: the same spheres and targets with
// the nitinol set; the circular plans replayed through it.
TEST(BenchModels, ThePhysicalVariantKeepsSpheresAndTargetsAndReplaysTheCircularPlans) {
  evaluation::PaperProtocolOptions o;
  o.seed = 5;
  o.environments = 2;
  o.targets = 4;
  const auto circular_scenes = evaluation::paperProtocolScenes(o);
  o.model = "bending";
  const auto bending_scenes = evaluation::paperProtocolScenes(o);
  ASSERT_EQ(circular_scenes.size(), bending_scenes.size());
  for (std::size_t i = 0; i < circular_scenes.size(); ++i) {
    const io::Scene c = io::parseScene(circular_scenes[i].text, circular_scenes[i].path);
    const io::Scene b = io::parseScene(bending_scenes[i].text, bending_scenes[i].path);
    EXPECT_EQ(c.model, "circular");
    EXPECT_EQ(b.model, "bending");
    EXPECT_EQ(io::batchTargets(c), io::batchTargets(b));
    ASSERT_EQ(c.obstacles.size(), b.obstacles.size());
    // Exposed lengths keep the paper's range.
    for (std::size_t t = 0; t < 3; ++t) {
      EXPECT_DOUBLE_EQ(b.tubes[t].min_length, 0.0);
      EXPECT_DOUBLE_EQ(b.tubes[t].max_length, c.tubes[t].max_length);
      EXPECT_DOUBLE_EQ(b.tubes[t].curvature, c.tubes[t].curvature);
    }
  }
  const planner::Method sqp = planner::Method::kSqp;
  const evaluation::BenchGroup circular =
      evaluation::runBenchGroup("c", "models", circular_scenes, {{sqp, 0, std::nullopt}});
  evaluation::BenchGroup bending =
      evaluation::runBenchGroup("b", "models", bending_scenes, {{sqp, 0, std::nullopt}});
  bending.model = "bending";
  evaluation::replayCircularPlans(bending, circular, bending_scenes);
  // One miss per circular attempt, each the bending tip of that q, computed here.
  const auto& planned = circular.methods.front().targets;
  ASSERT_EQ(bending.replay_miss.size(), planned.size());
  for (std::size_t k = 0; k < planned.size(); ++k) {
    const io::Scene b = io::parseScene(bending_scenes[planned[k].scene].text, "b.json");
    const auto model = io::robotModel(b);
    const Eigen::Vector3d target = io::batchTargets(b)[planned[k].target];
    EXPECT_DOUBLE_EQ(bending.replay_miss[k], (model->tip(planned[k].q) - target).norm());
  }
  // Replayed through the circular model itself, a valid plan misses by at
  // most the tolerance: the replay is of the planned q.
  evaluation::BenchGroup self = circular;
  evaluation::replayCircularPlans(self, circular, circular_scenes);
  for (std::size_t k = 0; k < planned.size(); ++k)
    if (planned[k].success) {
      EXPECT_LE(self.replay_miss[k], 0.3);
    }
  // The models table and JSON carry the rows.
  evaluation::BenchGroup c = circular;
  c.model = "circular";
  const std::string text = evaluation::benchText({c, bending}, sqp);
  EXPECT_NE(text.find("== models"), std::string::npos) << text;
  EXPECT_NE(text.find("bending"), std::string::npos) << text;
  const auto json = nlohmann::json::parse(evaluation::benchJson({c, bending}, sqp));
  ASSERT_EQ(json["groups"].size(), 2u);
  EXPECT_EQ(json["groups"][1]["model"], "bending");
  EXPECT_EQ(json["groups"][1]["replay_miss"].size(), planned.size());
}

}  // namespace
