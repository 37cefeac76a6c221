// Private to the planner library: which restarts of one target count.
#pragma once

namespace cannula::planner::detail {

/// The stopping rule of Planner::plan, applied to finished restarts in
/// restart order (so the result does not depend on the thread count):
/// - restarts [0, minimum) always count;
/// - once a valid plan exists, `patience` restarts in a row that do not lower
///   the best valid cost by more than a relative 1e-6 end the run (patience
///   0: never early);
/// - when none of the first `minimum` is valid, the run is extended restart
///   by restart up to `cap`, and ends once a valid plan exists and `patience`
///   further restarts did not improve it (at once for patience 0);
/// - a restart stopped by the time limit ends the run with itself.
/// Not thread safe: the planner calls it under its lock.
class RestartSchedule {
 public:
  /// Clamps its arguments to a sensible run: at least one restart, a cap
  /// of at least the minimum, no negative patience.
  RestartSchedule(int minimum, int cap, int patience);

  /// The restarts that always count, and the most that may run in all.
  int minimum() const { return minimum_; }
  int cap() const { return cap_; }

  /// Restarts that count are [0, end()); end() only shrinks, except once
  /// when the run is extended past the minimum.
  int end() const { return end_; }
  /// Restarts [0, decided()) have been recorded.
  int decided() const { return decided_; }
  /// Whether restart decided() still counts (is to be recorded).
  bool open() const { return decided_ < end_; }
  /// Whether the run was extended past the minimum.
  bool extended() const { return extended_; }

  /// Whether a valid plan of cost `cost` would improve on the best valid one
  /// so far (always, before any): a restart that would not need no check.
  bool wouldImprove(double cost) const;

  /// Records restart decided(): whether it is known valid, its cost, and
  /// whether the time limit stopped it. Requires open().
  void record(bool valid, double cost, bool timed_out);

 private:
  int minimum_;
  int cap_;
  int patience_;
  int end_;
  int decided_ = 0;
  bool extended_ = false;
  bool have_valid_ = false;
  double best_ = 0.0;
  int since_improvement_ = 0;
};

/// Where extended restart e (0 for the first restart past the minimum)
/// starts, given `candidates` further candidates of the global stage: at
/// candidate e / 2 when e is even and candidates are left (candidate >= 0),
/// else at random stream `stream` (candidate -1). The random restarts keep
/// their order: the first extended one takes stream `first_stream`, the
/// next first_stream + 1, and so on.
struct ExtendedStart {
  int candidate = -1;
  int stream = 0;
};
inline ExtendedStart extendedStart(int e, int candidates, int first_stream) {
  if (e % 2 == 0 && e / 2 < candidates) return {e / 2, 0};
  const int taken = (e + 1) / 2 < candidates ? (e + 1) / 2 : candidates;  // before e
  return {-1, first_stream + e - taken};
}

}  // namespace cannula::planner::detail
