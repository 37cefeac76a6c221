// The stopping rule of Planner::plan on its own (planner/restart_schedule.h):
// restart outcomes fed in order, the restarts that count read back.
#include <gtest/gtest.h>

#include <stdexcept>
#include <utility>
#include <vector>

#include "restart_schedule.h"

namespace cannula::planner::detail {
namespace {

struct Outcome {
  bool valid;
  double cost;
  bool timed_out = false;
};

// Records outcomes while the schedule is open; returns how many counted.
int run(RestartSchedule& schedule, const std::vector<Outcome>& outcomes) {
  for (const Outcome& o : outcomes) {
    if (!schedule.open()) break;
    schedule.record(o.valid, o.cost, o.timed_out);
  }
  return schedule.end();
}

TEST(RestartSchedule, TheMinimumAlwaysCountsWithoutPatience) {
  RestartSchedule s(4, 100, 0);
  EXPECT_EQ(run(s, {{true, 5}, {true, 5}, {true, 5}, {true, 5}, {true, 1}}), 4);
  EXPECT_FALSE(s.open());
  EXPECT_FALSE(s.extended());
  EXPECT_THROW(s.record(true, 0, false), std::logic_error);
}

TEST(RestartSchedule, PatienceEndsTheRunOnceAValidPlanStopsImproving) {
  RestartSchedule s(10, 100, 3);
  // Valid at 1 (cost 5), improved at 2 (4); 3, 4, 5 do not improve: end 6.
  EXPECT_EQ(run(s, {{false, 1}, {true, 5}, {true, 4}, {true, 4}, {false, 0}, {true, 9}, {true, 1}}),
            6);
  // An improvement of no more than a relative 1e-6 is none.
  RestartSchedule t(10, 100, 2);
  EXPECT_EQ(run(t, {{true, 1.0}, {true, 1.0 - 1e-7}, {true, 1.0 - 2e-7}, {true, 0.5}}), 3);
  EXPECT_TRUE(t.wouldImprove(0.5));
  EXPECT_FALSE(t.wouldImprove(1.0 - 1e-7));
}

TEST(RestartSchedule, NoValidPlanInTheMinimumExtendsUpToTheCap) {
  RestartSchedule s(3, 8, 2);
  std::vector<Outcome> none(20, {false, 1});
  EXPECT_EQ(run(s, none), 8);
  EXPECT_TRUE(s.extended());
  // A first valid plan past the minimum: `patience` more, then the end.
  RestartSchedule t(3, 100, 2);
  EXPECT_EQ(run(t, {{false, 1},
                    {false, 1},
                    {false, 1},
                    {false, 1},
                    {true, 7},
                    {true, 8},
                    {true, 9},
                    {true, 1}}),
            7);
  // With patience 0 the first valid plan past the minimum ends the run at once.
  RestartSchedule u(3, 100, 0);
  EXPECT_EQ(run(u, {{false, 1}, {false, 1}, {false, 1}, {false, 1}, {true, 7}, {true, 1}}), 5);
  // A cap at the minimum never extends.
  RestartSchedule v(3, 3, 2);
  EXPECT_EQ(run(v, none), 3);
  EXPECT_FALSE(v.extended());
}

TEST(RestartSchedule, ATimedOutRestartEndsTheRunWithItself) {
  RestartSchedule s(10, 100, 3);
  EXPECT_EQ(run(s, {{false, 1}, {true, 2}, {false, 1, true}, {true, 0}}), 3);
  // Also during an extension.
  RestartSchedule t(2, 100, 3);
  EXPECT_EQ(run(t, {{false, 1}, {false, 1}, {false, 1}, {false, 1, true}, {true, 0}}), 4);
  EXPECT_TRUE(t.extended());
}

TEST(RestartSchedule, ArgumentsAreClampedToASensibleRun) {
  RestartSchedule s(0, -5, -1);  // at least one restart, cap >= minimum, no patience
  EXPECT_EQ(s.end(), 1);
  EXPECT_EQ(run(s, {{false, 1}, {false, 1}}), 1);
}

// Extended restarts alternate the global stage's further candidates with
// random streams, which keep their order, until the candidates run out.
TEST(RestartSchedule, ExtendedRestartsAlternateCandidatesAndStreamsInOrder) {
  std::vector<std::pair<int, int>> got;
  for (int e = 0; e < 9; ++e) {
    const ExtendedStart s = extendedStart(e, 3, 10);
    got.emplace_back(s.candidate, s.candidate >= 0 ? 0 : s.stream);
  }
  const std::vector<std::pair<int, int>> expected = {{0, 0},   {-1, 10}, {1, 0},   {-1, 11}, {2, 0},
                                                     {-1, 12}, {-1, 13}, {-1, 14}, {-1, 15}};
  EXPECT_EQ(got, expected);
  // Without candidates: the streams from first_stream on, as before.
  for (int e = 0; e < 5; ++e) {
    EXPECT_EQ(extendedStart(e, 0, 10).candidate, -1);
    EXPECT_EQ(extendedStart(e, 0, 10).stream, 10 + e);
  }
}

}  // namespace
}  // namespace cannula::planner::detail
