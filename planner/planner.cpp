#include "cannula/planner/planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <vector>

#include "cannula/core/math.h"
#include "cannula/planner/validation.h"
#include "solvers.h"

namespace cannula::planner {

namespace {

// Uniform in [0, 1) from the top 53 bits: the same on every standard library,
// unlike std::uniform_real_distribution.
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

std::string formatSeconds(double s) {
  std::ostringstream out;
  out << s;
  return out.str();
}

struct Attempt {
  Eigen::VectorXd q;
  ValidationReport report;
  double cost = 0.0;
};

// A failed attempt is better when it reaches the target (then: more
// clearance), else when its tip is closer.
bool betterFailure(const Attempt& a, const Attempt& b) {
  if (a.report.tip_ok != b.report.tip_ok) return a.report.tip_ok;
  if (a.report.tip_ok) return a.report.min_clearance > b.report.min_clearance;
  return a.report.tip_error < b.report.tip_error;
}

}  // namespace

Eigen::VectorXd initialConfiguration(const kinematics::KinematicModel& model,
                                     const PlannerOptions& options, int restart) {
  // One stream per restart, so restart k does not depend on how many draws the
  // restarts before it used.
  std::seed_seq seq{static_cast<std::uint32_t>(options.seed & 0xffffffffu),
                    static_cast<std::uint32_t>(options.seed >> 32),
                    static_cast<std::uint32_t>(restart)};
  std::mt19937_64 rng(seq);
  // Restarts past the minimum that are odd-numbered beyond it spread wider:
  // lengths up to twice the paper's range (within max_length).
  const bool wide = restart >= options.restarts && (restart - options.restarts) % 2 == 1;
  Eigen::VectorXd q(static_cast<Eigen::Index>(model.dof()));
  for (std::size_t i = 0; i < model.tubeCount(); ++i) {
    const kinematics::Tube& tube = model.tube(i);
    double range = tube.curvature > 0.0
                       ? tube.radiusOfCurvature()
                       : std::min(tube.max_length, options.straight_initial_length);
    if (wide) range = std::min(tube.max_length, 2.0 * range);
    const double l = uniform01(rng) * range;
    q[2 * i] = std::min(std::max(l, tube.min_length), tube.max_length);
    q[2 * i + 1] = uniform01(rng) * kTwoPi;
  }
  return q;
}

Planner::Planner(const kinematics::KinematicModel& model, const geometry::ObstacleSet& obstacles,
                 double clearance, PlannerOptions options)
    : Planner(model, obstacles, obstacles, clearance, std::move(options)) {}

Planner::Planner(const kinematics::KinematicModel& model, const geometry::ObstacleSet& obstacles,
                 const geometry::ObstacleSet& cost_obstacles, double clearance,
                 PlannerOptions options)
    : model_(model),
      obstacles_(obstacles),
      cost_obstacles_(cost_obstacles),
      clearance_(clearance),
      options_(std::move(options)) {
  if (cost_obstacles.size() != obstacles.size())
    throw std::invalid_argument("Planner: cost_obstacles must stand one for one for obstacles");
}

PlanResult Planner::plan(const Eigen::Vector3d& target_W) const {
  const auto started = std::chrono::steady_clock::now();
  PlanResult result;
  result.method = options_.method;
  result.target = target_W;

  const bool paper = options_.method == "paper";
  // The optimizer's cost: exact for the paper method (the reference), else on
  // the stand-ins (distance fields) when given. The reported cost is exact.
  const geometry::ObstacleSet& optimized = paper ? obstacles_ : cost_obstacles_;
  const CostFunction cost(model_, optimized, options_.spacing, options_.barrier_distance);
  const Bounds bounds = detail::configurationBounds(model_);
  detail::SolveContext context{model_, cost, bounds, target_W, options_, std::nullopt};
  if (options_.hasTimeLimit())
    context.deadline = started + std::chrono::duration_cast<detail::Clock::duration>(
                                     std::chrono::duration<double>(options_.time_limit));
  ValidationOptions vopts;
  vopts.tolerance = options_.tolerance;
  vopts.clearance = clearance_;
  vopts.accuracy = options_.validation_tolerance;
  ValidationOptions certify = vopts;
  certify.certify_only = true;

  // Restarts run on `threads` workers, each taking the next restart index;
  // restart k depends only on its own seed. Which restarts count is decided
  // in restart order (the early-stopping rule and the time limit), so the
  // result is the same whatever the thread count; work done past the
  // decided end is discarded.
  //
  // The paper method validates every restart in full (the reference). The
  // others validate lazily, in restart order: a restart is checked only when
  // its cost beats the best valid plan so far (else it could not be chosen),
  // and only to decide validity; the chosen plan is then validated once more
  // to report its clearance to validation_tolerance.
  auto solve = paper ? &detail::paperSolve : &detail::sqpSolve;
  const int patience = paper ? 0 : options_.patience;
  struct Slot {
    bool done = false;
    bool checked = false;
    Attempt attempt;
    long evaluations = 0;
    bool timed_out = false;
  };
  // Restarts [0, restarts) always count. When none of them is valid the run
  // is extended, restart by restart, up to restartCap(): `end` grows to the
  // cap once restart restarts-1 has been judged without a valid plan.
  const int minimum = std::max(options_.restarts, 1);
  const int cap = std::max(options_.restartCap(), minimum);
  std::vector<Slot> slots(static_cast<std::size_t>(minimum));
  std::mutex mutex;
  int next = 0;             // next restart to hand out
  int end = minimum;        // restarts that count: [0, end)
  bool extended = false;    // past the minimum, looking for a first valid plan
  int decided = 0;          // restarts [0, decided) have been judged
  bool rule_valid = false;  // the best valid cost so far
  double rule_best = 0.0;
  int since_improvement = 0;
  std::exception_ptr failure;
  auto beats = [&](double c) { return !rule_valid || c < rule_best - 1e-6 * std::abs(rule_best); };
  auto judge = [&]() {  // under the lock: apply the rule to finished restarts in order
    while (decided < end && static_cast<std::size_t>(decided) < slots.size() &&
           slots[static_cast<std::size_t>(decided)].done) {
      Slot& slot = slots[static_cast<std::size_t>(decided)];
      ++decided;
      if (!slot.checked && beats(slot.attempt.cost)) {
        slot.attempt.report = validate(model_, obstacles_, slot.attempt.q, target_W, certify);
        slot.checked = true;
      }
      if (slot.timed_out) {
        end = decided;
        break;
      }
      if (slot.checked && slot.attempt.report.valid && beats(slot.attempt.cost)) {
        rule_valid = true;
        rule_best = slot.attempt.cost;
        since_improvement = 0;
      } else if (rule_valid) {
        ++since_improvement;
      }
      if (patience > 0 && rule_valid && since_improvement >= patience) {
        end = decided;
        break;
      }
      // Past the minimum only a first valid plan was wanted: stop once one
      // exists and `patience` restarts did not improve it (at once for 0).
      if (extended && rule_valid && since_improvement >= patience) {
        end = decided;
        break;
      }
      if (decided == end && !rule_valid && !extended && end < cap) {
        extended = true;
        end = cap;
      }
    }
  };
  auto worker = [&]() {
    for (;;) {
      int r;
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (failure || next >= end) return;
        r = next++;
        if (static_cast<std::size_t>(r) >= slots.size())
          slots.resize(static_cast<std::size_t>(r) + 1);
      }
      try {
        Slot slot;
        detail::SolveOutcome solved = solve(context, initialConfiguration(model_, options_, r));
        slot.evaluations = solved.evaluations;
        slot.timed_out = solved.timed_out || context.pastDeadline();
        slot.attempt.q = std::move(solved.q);
        slot.attempt.cost = cost.cost(slot.attempt.q);
        if (paper) {
          slot.attempt.report = validate(model_, obstacles_, slot.attempt.q, target_W, vopts);
          slot.checked = true;
        }
        slot.done = true;
        std::lock_guard<std::mutex> lock(mutex);
        slots[static_cast<std::size_t>(r)] = std::move(slot);
        judge();
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!failure) failure = std::current_exception();
        return;
      }
    }
  };
  // Each worker runs one restart at a time, so at most threads - 1 restarts
  // past the decided end are wasted.
  const int threads = std::max(1, std::min(options_.threads, cap));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);

  bool have_valid = false, have_attempt = false;
  Attempt best_valid, best_failed;
  bool timed_out = false;
  for (int r = 0; r < end; ++r) {
    Slot& slot = slots[static_cast<std::size_t>(r)];
    Attempt& attempt = slot.attempt;
    result.evaluations += slot.evaluations;
    timed_out = timed_out || slot.timed_out;
    ++result.restarts;
    if (slot.checked) ++result.checked_restarts;
    result.outcomes.push_back(
        {attempt.q, attempt.report.valid, slot.checked, attempt.cost,
         (model_.tip(attempt.q) - target_W).norm(),
         slot.checked ? attempt.report.min_clearance : std::numeric_limits<double>::quiet_NaN()});
    if (!slot.checked) continue;
    if (attempt.report.valid) {
      ++result.valid_restarts;
      if (!have_valid || attempt.cost < best_valid.cost) best_valid = attempt;
      have_valid = true;
    } else if (!have_attempt || betterFailure(attempt, best_failed)) {
      best_failed = attempt;
      have_attempt = true;
    }
  }

  Attempt* chosen = have_valid ? &best_valid : (have_attempt ? &best_failed : nullptr);
  if (chosen != nullptr) {
    if (!paper) {
      // The lazy checks only decided validity: report the chosen plan's
      // clearance to accuracy (the verdict is the same), and its exact cost.
      chosen->report = validate(model_, obstacles_, chosen->q, target_W, vopts);
      if (optimized.obstacles() != obstacles_.obstacles())  // stand-ins were used
        chosen->cost = CostFunction(model_, obstacles_, options_.spacing, options_.barrier_distance)
                           .cost(chosen->q);
    }
    result.q = chosen->q;
    result.tip = chosen->report.tip;
    result.tip_error = chosen->report.tip_error;
    result.cost = chosen->cost;
    result.min_clearance = chosen->report.min_clearance;
    result.closest_obstacle = chosen->report.closest_obstacle;
  }
  result.timed_out = timed_out;
  if (have_valid && chosen->report.valid) {
    result.status = PlanStatus::kSuccess;
  } else {
    result.status = PlanStatus::kFailed;
    const std::string past = result.restarts > minimum
                                 ? " (none of the first " + std::to_string(minimum) + " valid)"
                                 : "";
    const std::string ran =
        timed_out ? "time limit of " + formatSeconds(options_.time_limit) + " s reached after " +
                        std::to_string(result.restarts) +
                        (result.restarts > minimum ? " restarts" + past
                                                   : " of " + std::to_string(minimum) + " restarts")
                  : "no valid plan in " + std::to_string(result.restarts) + " restarts" + past;
    result.reason = chosen == nullptr ? ran : ran + "; best attempt: " + chosen->report.reason;
  }
  result.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return result;
}

}  // namespace cannula::planner
