#include <gtest/gtest.h>

#include <cmath>

#include "cannula/evaluation/problem.h"
#include "cannula/geometry/sphere.h"
#include "cannula/io/scene.h"
#include "cannula/planner/validation.h"
#include "planner/step_clock.h"

namespace cannula::planner {
namespace {

using evaluation::loadProblem;
using evaluation::Problem;

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

// These tests are about the seed paper's method, the reference, whatever the
// default method is: the example scene with planner.method = "paper".
std::unique_ptr<Problem> loadPaperExample() {
  io::Scene scene = io::loadScene(kExample);
  scene.planner.method = planner::Method::kPaper;
  return std::make_unique<Problem>(std::move(scene));
}

TEST(Planner, PlansTheExampleAndThePlanIsValid) {
  const auto problem = loadPaperExample();
  const Eigen::Vector3d target = *problem->scene.target;
  const PlanResult plan = problem->planner.plan(target);
  ASSERT_TRUE(plan.success()) << plan.reason;
  EXPECT_EQ(plan.method, planner::Method::kPaper);
  EXPECT_EQ(plan.restarts, 10);
  EXPECT_GE(plan.valid_restarts, 1);
  // Re-check independently of what the planner reports.
  ValidationOptions o;
  o.tolerance = problem->scene.planner.tolerance;
  o.spacing = 0.05;
  const auto report = validate(problem->model, problem->obstacles, plan.q, target, o);
  EXPECT_TRUE(report.valid) << report.reason;
  EXPECT_NEAR(report.tip_error, plan.tip_error, 1e-12);
  EXPECT_NEAR(report.min_clearance, plan.min_clearance, 1e-3);
  EXPECT_NEAR((problem->model.tip(plan.q) - plan.tip).norm(), 0.0, 1e-12);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_GE(plan.q[2 * i], 0.0);
    EXPECT_LE(plan.q[2 * i], 20.0);
    EXPECT_GE(plan.q[2 * i + 1], 0.0);
    EXPECT_LT(plan.q[2 * i + 1], 2 * M_PI);
  }
}

TEST(Planner, SameSeedSamePlan) {
  const auto problem = loadPaperExample();
  const Eigen::Vector3d target(9, 11, 13);
  const PlanResult a = problem->planner.plan(target);
  const PlanResult b = problem->planner.plan(target);
  ASSERT_EQ(a.q.size(), b.q.size());
  EXPECT_EQ(a.q, b.q);  // bit for bit
  EXPECT_EQ(a.cost, b.cost);
}

TEST(Planner, ValidPlanOfLowestCostWins) {
  const auto problem = loadPaperExample();
  const PlanResult best = problem->planner.plan(*problem->scene.target);
  ASSERT_TRUE(best.success());
  ASSERT_EQ(best.outcomes.size(), 10u);
  int valid = 0;
  for (const RestartOutcome& o : best.outcomes) {
    if (!o.valid) continue;
    ++valid;
    EXPECT_GE(o.cost, best.cost);
  }
  EXPECT_EQ(valid, best.valid_restarts);
}

TEST(Planner, InitialConfigurationsFollowThePaper) {
  const auto problem = loadPaperExample();
  PlannerOptions o = problem->scene.planner;
  o.restarts = 200;  // restarts past the minimum spread wider (below)
  for (int r = 0; r < 200; ++r) {
    const Eigen::VectorXd q = initialConfiguration(problem->model, o, r);
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_GE(q[2 * i], 0.0);
      EXPECT_LE(q[2 * i], problem->model.tube(i).radiusOfCurvature());
      EXPECT_GE(q[2 * i + 1], 0.0);
      EXPECT_LT(q[2 * i + 1], 2 * M_PI);
    }
  }
}

// Restarts past planner.restarts alternate between the paper's range and
// twice it (within max_length).
TEST(Planner, InitialConfigurationsPastTheMinimumSpreadWider) {
  const auto problem = loadPaperExample();
  const PlannerOptions o = problem->scene.planner;
  bool beyond = false;
  for (int r = o.restarts; r < o.restarts + 200; ++r) {
    const Eigen::VectorXd q = initialConfiguration(problem->model, o, r);
    const bool wide = (r - o.restarts) % 2 == 1;
    for (std::size_t i = 0; i < 3; ++i) {
      const kinematics::Tube& tube = problem->model.tube(i);
      EXPECT_GE(q[2 * i], 0.0);
      EXPECT_LE(q[2 * i], std::min(tube.max_length, (wide ? 2.0 : 1.0) * tube.radiusOfCurvature()));
      beyond = beyond || q[2 * i] > tube.radiusOfCurvature();
    }
  }
  EXPECT_TRUE(beyond);
}

TEST(Planner, UnreachableTargetFailsWithReason) {
  const auto problem = loadPaperExample();
  const PlanResult plan = problem->planner.plan({10, 10, -30});
  EXPECT_FALSE(plan.success());
  EXPECT_NE(plan.reason.find("from the target"), std::string::npos) << plan.reason;
  EXPECT_TRUE(plan.hasAttempt());
  EXPECT_GT(plan.tip_error, 0.3);
}

TEST(Planner, TargetInsideAnObstacleFails) {
  const auto problem = loadPaperExample();
  const PlanResult plan = problem->planner.plan({10.0, 10.5, 6.0});  // centre of "vessel"
  EXPECT_FALSE(plan.success());
  EXPECT_LE(plan.min_clearance, 0.0);
}

}  // namespace
}  // namespace cannula::planner

namespace cannula::planner {
namespace {

// On a clock that advances 1 ms a reading, a limit of 0.02 s lasts 20
// readings: the paper method reads it every iteration, so the run stops
// within the first restarts and says so, on any machine.
TEST(Planner, TimeLimitStopsRestartsAndSaysSo) {
  const auto problem = loadPaperExample();
  PlannerOptions options = problem->scene.planner;
  options.time_limit = 0.02;
  options.clock = test::stepClock(1e-3);
  const Planner planner(problem->model, problem->obstacles, problem->scene.clearance, options);
  const PlanResult plan = planner.plan({10, 10, -30});  // unreachable: every restart runs long
  EXPECT_FALSE(plan.success());
  EXPECT_TRUE(plan.timed_out);
  EXPECT_GE(plan.restarts, 1);
  EXPECT_LT(plan.restarts, 10);
  EXPECT_NE(plan.reason.find("time limit of 0.02 s reached after " + std::to_string(plan.restarts) +
                             " of 10 restarts"),
            std::string::npos)
      << plan.reason;
  // time_s is measured on the same clock.
  EXPECT_GE(plan.time_s, 0.02);
  // Without the limit the same clock changes nothing: all 10 restarts run.
  options.time_limit = 0.0;
  const PlanResult all =
      Planner(problem->model, problem->obstacles, problem->scene.clearance, options)
          .plan({10, 10, -30});
  EXPECT_FALSE(all.timed_out);
  EXPECT_EQ(all.restarts, 10);
}

TEST(Planner, CancelIsAskedBeforeEachRestartAndStopsThePlan) {
  const auto problem = loadPaperExample();
  const Eigen::Vector3d target = *problem->scene.target;
  const PlanResult plain = problem->planner.plan(target);
  PlannerOptions options = problem->planner.options();
  int asked = 0;
  // Never cancelling changes nothing; it is asked before each restart and
  // once more when the restarts are done (one thread).
  options.cancel = [&asked] { return ++asked < 0; };
  const PlanResult same = problem->plannerWith(options).plan(target);
  EXPECT_EQ(same.q, plain.q);  // bit for bit
  EXPECT_EQ(same.cost, plain.cost);
  EXPECT_EQ(same.restarts, 10);
  EXPECT_EQ(asked, 11);
  // Cancelling on the third ask: two restarts ran, then plan() throws.
  asked = 0;
  options.cancel = [&asked] { return ++asked >= 3; };
  EXPECT_THROW(problem->plannerWith(options).plan(target), Cancelled);
  EXPECT_EQ(asked, 3);
}

TEST(Planner, OnRestartTellsEachRestartAndChangesNothing) {
  const auto problem = loadPaperExample();
  const Eigen::Vector3d target = *problem->scene.target;
  const PlanResult plain = problem->planner.plan(target);
  PlannerOptions options = problem->planner.options();
  std::vector<std::pair<int, int>> told;
  options.on_restart = [&told](int restart, int planned) { told.emplace_back(restart, planned); };
  const PlanResult same = problem->plannerWith(options).plan(target);
  EXPECT_EQ(same.q, plain.q);  // bit for bit
  EXPECT_EQ(same.cost, plain.cost);
  ASSERT_EQ(told.size(), static_cast<std::size_t>(same.restarts));
  for (std::size_t k = 0; k < told.size(); ++k) {
    EXPECT_EQ(told[k].first, static_cast<int>(k));
    EXPECT_GE(told[k].second, options.restarts);
  }
  // An unreachable target runs past the minimum (sqp: up to 100 restarts;
  // the paper method runs exactly `restarts`): the count planned grows.
  told.clear();
  options.method = Method::kSqp;
  const PlanResult failed = problem->plannerWith(options).plan({10, 10, -30});
  ASSERT_EQ(told.size(), static_cast<std::size_t>(failed.restarts));
  EXPECT_GT(told.back().second, options.restarts);
}

}  // namespace
}  // namespace cannula::planner
