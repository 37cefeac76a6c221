#include "restart_schedule.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace cannula::planner::detail {

RestartSchedule::RestartSchedule(int minimum, int cap, int patience)
    : minimum_(std::max(minimum, 1)),
      cap_(std::max(cap, minimum_)),
      patience_(std::max(patience, 0)),
      end_(minimum_) {}

bool RestartSchedule::wouldImprove(double cost) const {
  return !have_valid_ || cost < best_ - 1e-6 * std::abs(best_);
}

void RestartSchedule::record(bool valid, double cost, bool timed_out) {
  if (!open()) throw std::logic_error("RestartSchedule::record: the run has ended");
  ++decided_;
  if (timed_out) {
    end_ = decided_;
    return;
  }
  if (valid && wouldImprove(cost)) {
    have_valid_ = true;
    best_ = cost;
    since_improvement_ = 0;
  } else if (have_valid_) {
    ++since_improvement_;
  }
  if (patience_ > 0 && have_valid_ && since_improvement_ >= patience_) {
    end_ = decided_;
    return;
  }
  // Past the minimum only a first valid plan was wanted: stop once one
  // exists and `patience` restarts did not improve it (at once for 0).
  if (extended_ && have_valid_ && since_improvement_ >= patience_) {
    end_ = decided_;
    return;
  }
  if (decided_ == end_ && !have_valid_ && !extended_ && end_ < cap_) {
    extended_ = true;
    end_ = cap_;
  }
}

}  // namespace cannula::planner::detail
