// A clock for PlannerOptions::clock that advances a fixed step at every
// reading: a time limit then stops the planner after a set number of
// readings, whatever the machine's speed, so tests of the time limit assert
// behaviour (the reason, the restart count), never the wall clock.
#pragma once

#include <atomic>
#include <functional>
#include <memory>

namespace cannula::test {

inline std::function<double()> stepClock(double step) {
  auto readings = std::make_shared<std::atomic<long>>(0);
  return [readings, step] { return step * static_cast<double>(readings->fetch_add(1)); };
}

}  // namespace cannula::test
