#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "cannula/core/error.h"
#include "cannula/evaluation/problem.h"
#include "cannula/geometry/sphere.h"
#include "cannula/io/scene.h"
#include "cannula/planner/validation.h"

namespace cannula::planner {
namespace {

using evaluation::loadProblem;
using evaluation::Problem;

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

PlannerOptions sqpOptions(const Problem& problem) {
  PlannerOptions o = problem.scene.planner;
  o.method = planner::Method::kSqp;
  return o;
}

// The early-stopping rule of PlannerOptions::patience, replayed from the
// per-restart outcomes: the number of restarts that should have run.
int expectedRestarts(const PlanResult& plan, int patience, int restarts) {
  bool have = false;
  double best = 0.0;
  int since = 0;
  for (int r = 0; r < static_cast<int>(plan.outcomes.size()); ++r) {
    const RestartOutcome& o = plan.outcomes[static_cast<std::size_t>(r)];
    if (o.valid && (!have || o.cost < best - 1e-6 * std::abs(best))) {
      have = true;
      best = o.cost;
      since = 0;
    } else if (have) {
      ++since;
    }
    if (patience > 0 && have && since >= patience) return r + 1;
  }
  return restarts;
}

TEST(SqpPlanner, ExampleTargetsAreValidPlans) {
  const auto problem = loadProblem(kExample);
  const Planner planner(problem->model, problem->obstacles, problem->scene.clearance,
                        sqpOptions(*problem));
  for (const Eigen::Vector3d& target : problem->scene.targets) {
    const PlanResult plan = planner.plan(target);
    ASSERT_TRUE(plan.success()) << plan.reason;
    EXPECT_EQ(plan.method, planner::Method::kSqp);
    // Re-check independently, with a finer initial search than the planner's.
    ValidationOptions o;
    o.tolerance = problem->scene.planner.tolerance;
    o.spacing = 0.05;
    const ValidationReport report = validate(problem->model, problem->obstacles, plan.q, target, o);
    EXPECT_TRUE(report.valid) << report.reason;
    EXPECT_LE(plan.tip_error, problem->scene.planner.tolerance);
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_GE(plan.q[2 * i], 0.0);
      EXPECT_LE(plan.q[2 * i], 20.0);
      EXPECT_GE(plan.q[2 * i + 1], 0.0);
      EXPECT_LT(plan.q[2 * i + 1], 2 * M_PI);
    }
    // The winner is the valid restart of lowest cost.
    for (const RestartOutcome& r : plan.outcomes) {
      if (r.valid) {
        EXPECT_GE(r.cost, plan.cost);
      }
    }
  }
}

TEST(SqpPlanner, SameResultWhateverTheThreadCount) {
  const auto problem = loadProblem(kExample);
  PlannerOptions one = sqpOptions(*problem), three = one;
  three.threads = 3;
  const Planner a(problem->model, problem->obstacles, problem->scene.clearance, one);
  const Planner b(problem->model, problem->obstacles, problem->scene.clearance, three);
  for (const Eigen::Vector3d& target : problem->scene.targets) {
    const PlanResult pa = a.plan(target), pb = b.plan(target);
    EXPECT_EQ(pa.q, pb.q);  // bit for bit
    EXPECT_EQ(pa.cost, pb.cost);
    EXPECT_EQ(pa.restarts, pb.restarts);
    EXPECT_EQ(pa.valid_restarts, pb.valid_restarts);
    EXPECT_EQ(pa.evaluations, pb.evaluations);
  }
}

TEST(SqpPlanner, RestartsStopByThePatienceRule) {
  const auto problem = loadProblem(kExample);
  bool stopped_early = false;
  for (int patience : {1, 2}) {
    PlannerOptions o = sqpOptions(*problem);
    o.patience = patience;
    const Planner planner(problem->model, problem->obstacles, problem->scene.clearance, o);
    for (const Eigen::Vector3d& target : problem->scene.targets) {
      const PlanResult plan = planner.plan(target);
      EXPECT_EQ(plan.restarts, static_cast<int>(plan.outcomes.size()));
      EXPECT_EQ(plan.restarts, expectedRestarts(plan, patience, o.restarts));
      stopped_early = stopped_early || plan.restarts < o.restarts;
    }
  }
  EXPECT_TRUE(stopped_early);
}

TEST(SqpPlanner, PatienceZeroRunsEveryRestart) {
  const auto problem = loadProblem(kExample);
  PlannerOptions o = sqpOptions(*problem);
  o.patience = 0;
  const Planner planner(problem->model, problem->obstacles, problem->scene.clearance, o);
  // The global stage's starts come in addition to the random restarts.
  EXPECT_EQ(planner.plan(*problem->scene.target).restarts, o.global_starts + o.restarts);
}

TEST(SqpPlanner, PaperMethodIgnoresPatience) {
  const auto problem = loadProblem(kExample);
  PlannerOptions o = problem->scene.planner;
  o.method = planner::Method::kPaper;
  o.patience = 1;
  o.restarts = 3;
  const Planner planner(problem->model, problem->obstacles, problem->scene.clearance, o);
  EXPECT_EQ(planner.plan(*problem->scene.target).restarts, 3);
}

TEST(SqpPlanner, TimeLimitIsAStatus) {
  const auto problem = loadProblem(kExample);
  PlannerOptions o = sqpOptions(*problem);
  o.time_limit = 1e-9;
  const Planner planner(problem->model, problem->obstacles, problem->scene.clearance, o);
  const PlanResult plan = planner.plan(*problem->scene.target);
  EXPECT_LT(plan.restarts, o.restarts);
  if (!plan.success()) {
    EXPECT_NE(plan.reason.find("time limit"), std::string::npos) << plan.reason;
  }
}

const char* kScene = R"({
  "units": "cm",
  "robot": {"tubes": [{"radius_of_curvature": 10.0, "max_length": 20.0},
                      {"radius_of_curvature": 5.0, "max_length": 20.0}]},
  "start": {"position": [0, 0, 0], "direction": [0, 0, 1]},
  "target": [1, 2, 10],
  "planner": PLANNER
})";

io::Scene sceneWithPlanner(const std::string& planner) {
  std::string text = kScene;
  text.replace(text.find("PLANNER"), 7, planner);
  return io::parseScene(text, "/x/s.json");
}

TEST(SqpScene, ReadsTheMethodAndItsKeys) {
  const io::Scene scene = sceneWithPlanner(
      R"({"method": "sqp", "tip_fraction": 0.5, "cost_settle": 1e-3, "sqp_evaluations": 50,
          "patience": 0, "threads": 4})");
  EXPECT_EQ(scene.planner.method, planner::Method::kSqp);
  EXPECT_NEAR(scene.planner.tip_fraction, 0.5, 1e-15);
  EXPECT_NEAR(scene.planner.cost_settle, 1e-3, 1e-18);
  EXPECT_EQ(scene.planner.sqp_evaluations, 50);
  EXPECT_EQ(scene.planner.patience, 0);
  EXPECT_EQ(scene.planner.threads, 4);
}

TEST(SqpScene, RejectsBadValues) {
  for (const char* bad : {R"({"method": "fast"})", R"({"threads": 0})", R"({"tip_fraction": 1.5})",
                          R"({"tip_fraction": 0})", R"({"patience": -1})",
                          R"({"sqp_evaluations": 0})", R"({"cost_settle": -1})"}) {
    EXPECT_THROW(sceneWithPlanner(bad), cannula::InputError) << bad;
  }
}

// The optimizer may see any stand-in for the obstacles (distance fields in
// practice); validity is always decided on the exact ones. Here the stand-in
// lies outright (every sphere moved 100 cm away), so the optimizer ignores
// the real obstacles: plans it likes are often invalid, and the planner must
// say so rather than report them as successes.
TEST(SqpPlanner, SuccessNeverRestsOnTheOptimizersObstacles) {
  const auto problem = loadProblem(kExample);
  std::vector<std::shared_ptr<const geometry::Obstacle>> far;
  for (const auto& o : problem->obstacles.obstacles()) {
    const auto& s = dynamic_cast<const geometry::Sphere&>(*o);
    far.push_back(
        std::make_shared<geometry::Sphere>(s.center() + Eigen::Vector3d(100, 0, 0), s.radius()));
  }
  const geometry::ObstacleSet lies(far);
  PlannerOptions o = sqpOptions(*problem);
  o.patience = 0;  // every restart, so that many are checked
  const Planner planner(problem->model, problem->obstacles, lies, problem->scene.clearance, o);
  ValidationOptions v;
  v.tolerance = o.tolerance;
  v.clearance = problem->scene.clearance;
  int rejected = 0, successes = 0;
  std::vector<Eigen::Vector3d> targets = problem->scene.targets;
  for (double z : {4.0, 6.0, 8.0, 10.0}) targets.emplace_back(10.0, 10.5, z);  // around "vessel"
  for (const Eigen::Vector3d& target : targets) {
    const PlanResult plan = planner.plan(target);
    ASSERT_TRUE(plan.hasAttempt());
    const ValidationReport exact = validate(problem->model, problem->obstacles, plan.q, target, v);
    EXPECT_EQ(plan.success(), exact.valid) << target.transpose() << " " << exact.reason;
    successes += plan.success();
    for (const RestartOutcome& r : plan.outcomes) rejected += r.checked && !r.valid;
  }
  EXPECT_GT(rejected, 0);   // the lie mattered and validation caught it
  EXPECT_GT(successes, 0);  // and it does not fail everything
}

TEST(SqpPlanner, TimedOutSaysWhetherTheLimitStoppedTheRestarts) {
  const auto problem = loadProblem(kExample);
  PlannerOptions o = sqpOptions(*problem);
  EXPECT_FALSE(problem->plannerWith(o).plan(*problem->scene.target).timed_out);
  o.time_limit = 1e-9;
  const PlanResult cut = problem->plannerWith(o).plan(*problem->scene.target);
  EXPECT_TRUE(cut.timed_out);
  EXPECT_LT(cut.restarts, o.restarts);
}

}  // namespace
}  // namespace cannula::planner
