// Restarts past planner.restarts when no valid plan was found yet
// (PlannerOptions::max_restarts), and time limits that mean "none".
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "cannula/evaluation/problem.h"
#include "cannula/planner/validation.h"
#include "planner/step_clock.h"

namespace cannula::planner {
namespace {

using evaluation::loadProblem;
using evaluation::Problem;

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

// Targets spread over the example's workspace (deterministic): some are hard
// for a single restart.
std::vector<Eigen::Vector3d> workspaceTargets(int n) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector3d> out;
  while (static_cast<int>(out.size()) < n) {
    const Eigen::Vector3d t(10.0 + 6.0 * u(rng), 10.0 + 6.0 * u(rng), 9.0 + 6.0 * u(rng));
    out.push_back(t);
  }
  return out;
}

bool exactlyValid(const Problem& problem, const PlannerOptions& o, const PlanResult& plan) {
  ValidationOptions v;
  v.tolerance = o.tolerance;
  v.clearance = problem.scene.clearance;
  return plan.hasAttempt() &&
         validate(problem.model, problem.obstacles, plan.q, plan.target, v).valid;
}

// With one restart some targets fail; letting the planner go on past the
// minimum plans some of them, and every success it reports is valid.
TEST(Restarts, GoOnPastTheMinimumUntilAValidPlan) {
  const auto problem = loadProblem(kExample);
  PlannerOptions only = problem->scene.planner;
  only.restarts = 1;
  only.max_restarts = 1;   // exactly one restart: the old behaviour
  only.global_starts = 0;  // random restarts only (the global stage: test_tip_table.cpp)
  PlannerOptions more = only;
  more.max_restarts = 40;
  const Planner a = problem->plannerWith(only), b = problem->plannerWith(more);
  int failed_with_one = 0, rescued = 0;
  for (const Eigen::Vector3d& target : workspaceTargets(30)) {
    const PlanResult pa = a.plan(target);
    EXPECT_EQ(pa.restarts, 1);
    if (pa.success()) {
      // A first restart that is valid ends the run the same way.
      const PlanResult pb = b.plan(target);
      EXPECT_TRUE(pb.success());
      continue;
    }
    ++failed_with_one;
    const PlanResult pb = b.plan(target);
    EXPECT_GT(pb.restarts, 1) << target.transpose();
    EXPECT_LE(pb.restarts, 40);
    EXPECT_EQ(pb.restarts, static_cast<int>(pb.outcomes.size()));
    if (pb.success()) {
      ++rescued;
      EXPECT_TRUE(exactlyValid(*problem, more, pb));
      // The run stops once a valid plan exists and `patience` restarts in a
      // row did not improve on it (replayed from the outcomes).
      bool have = false;
      double best = 0.0;
      int since = 0, stop = -1;
      for (int r = 0; r < pb.restarts && stop < 0; ++r) {
        const RestartOutcome& o = pb.outcomes[static_cast<std::size_t>(r)];
        if (o.valid && (!have || o.cost < best - 1e-6 * std::abs(best))) {
          have = true;
          best = o.cost;
          since = 0;
        } else if (have) {
          ++since;
        }
        if (have && since >= more.patience) stop = r + 1;
      }
      EXPECT_EQ(pb.restarts, stop);
      EXPECT_FALSE(pb.outcomes.front().valid);
    } else {
      EXPECT_EQ(pb.restarts, 40);
      EXPECT_NE(pb.reason.find("no valid plan in 40 restarts (none of the first 1 valid)"),
                std::string::npos)
          << pb.reason;
    }
  }
  EXPECT_GT(failed_with_one, 0);  // the set is hard enough to show anything
  EXPECT_GT(rescued, 0);
}

TEST(Restarts, SameResultWhateverTheThreadCount) {
  const auto problem = loadProblem(kExample);
  PlannerOptions one = problem->scene.planner;
  one.restarts = 1;
  one.max_restarts = 30;
  PlannerOptions three = one;
  three.threads = 3;
  const Planner a = problem->plannerWith(one), b = problem->plannerWith(three);
  int extended = 0;
  for (const Eigen::Vector3d& target : workspaceTargets(30)) {
    const PlanResult pa = a.plan(target), pb = b.plan(target);
    EXPECT_EQ(pa.q, pb.q);  // bit for bit
    EXPECT_EQ(pa.restarts, pb.restarts);
    EXPECT_EQ(pa.valid_restarts, pb.valid_restarts);
    EXPECT_EQ(pa.evaluations, pb.evaluations);
    EXPECT_EQ(pa.success(), pb.success());
    extended += pa.restarts > 1;
  }
  EXPECT_GT(extended, 0);
}

// A target no tube set reaches runs to the cap: 100 by default without a
// time limit, max_restarts when given (restarts in all, the global stage's
// included); never fewer than global_starts + `restarts`.
TEST(Restarts, AnUnreachableTargetRunsToTheCap) {
  const auto problem = loadProblem(kExample);
  const Eigen::Vector3d far(10.0, 10.0, 500.0);
  PlannerOptions o = problem->scene.planner;
  o.restarts = 2;
  o.max_restarts = 7;
  PlanResult plan = problem->plannerWith(o).plan(far);
  EXPECT_FALSE(plan.success());
  EXPECT_EQ(plan.restarts, 7);
  ASSERT_EQ(o.global_starts, 2);  // seeds from the two sampled tips nearest `far`
  EXPECT_NE(plan.reason.find("no valid plan in 7 restarts (none of the first 4 valid)"),
            std::string::npos)
      << plan.reason;
  o.max_restarts = 1;  // below the minimum: the minimum
  EXPECT_EQ(problem->plannerWith(o).plan(far).restarts, 4);
  o.max_restarts = 0;
  EXPECT_EQ(o.restartCap(), 100);
  o.time_limit = 5.0;
  EXPECT_EQ(o.restartCap(), 1000000);
  o.time_limit = 1e300;  // "no limit"
  EXPECT_EQ(o.restartCap(), 100);
  o.method = planner::Method::kPaper;  // the reference runs as published unless told otherwise
  EXPECT_EQ(o.restartCap(), 2);
  o.max_restarts = 9;
  EXPECT_EQ(o.restartCap(), 9);
}

// A huge limit means none: it must not overflow the deadline into the past.
TEST(Restarts, AHugeTimeLimitIsNoLimit) {
  const auto problem = loadProblem(kExample);
  for (double limit : {1e10, 1e300, std::numeric_limits<double>::infinity()}) {
    PlannerOptions o = problem->scene.planner;
    o.time_limit = limit;
    EXPECT_FALSE(o.hasTimeLimit());
    const PlanResult plan = problem->plannerWith(o).plan(*problem->scene.target);
    EXPECT_TRUE(plan.success()) << limit << ": " << plan.reason;
    EXPECT_FALSE(plan.timed_out) << limit;
    EXPECT_EQ(plan.reason.find("time limit"), std::string::npos) << plan.reason;
  }
}

// With a time limit the run goes on until the limit (here: an unreachable
// target, no cap) and says so. On a clock of 0.1 ms a reading a restart
// reads it at most ~200 times (once per SQP evaluation), so a limit of 1 s
// lasts dozens of restarts, on any machine.
TEST(Restarts, ATimeLimitIsUsedWhenNoPlanIsFound) {
  const auto problem = loadProblem(kExample);
  PlannerOptions o = problem->scene.planner;
  o.time_limit = 1.0;
  o.clock = test::stepClock(1e-4);
  const PlanResult plan = problem->plannerWith(o).plan(Eigen::Vector3d(10.0, 10.0, 500.0));
  EXPECT_FALSE(plan.success());
  EXPECT_TRUE(plan.timed_out);
  EXPECT_NE(plan.reason.find("time limit of 1 s reached after " + std::to_string(plan.restarts) +
                             " restarts (none of the first " +
                             std::to_string(o.global_starts + o.restarts) + " valid)"),
            std::string::npos)
      << plan.reason;
  EXPECT_GE(plan.time_s, 1.0);
  EXPECT_GT(plan.restarts, 2 * o.restarts);
  // The same run with a cap below what the limit allows stops at the cap.
  o.max_restarts = 15;
  const PlanResult capped = problem->plannerWith(o).plan(Eigen::Vector3d(10.0, 10.0, 500.0));
  EXPECT_FALSE(capped.timed_out);
  EXPECT_EQ(capped.restarts, 15);
  EXPECT_NE(capped.reason.find("no valid plan in 15 restarts"), std::string::npos) << capped.reason;
}

}  // namespace
}  // namespace cannula::planner
