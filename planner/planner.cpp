#include "cannula/planner/planner.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include "cannula/planner/validation.h"
#include "solvers.h"

namespace cannula::planner {

namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;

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
  Eigen::VectorXd q(static_cast<Eigen::Index>(model.dof()));
  for (std::size_t i = 0; i < model.tubeCount(); ++i) {
    const kinematics::Tube& tube = model.tube(i);
    const double range = tube.curvature > 0.0
                             ? tube.radiusOfCurvature()
                             : std::min(tube.max_length, options.straight_initial_length);
    const double l = uniform01(rng) * range;
    q[2 * i] = std::min(std::max(l, tube.min_length), tube.max_length);
    q[2 * i + 1] = uniform01(rng) * kTwoPi;
  }
  return q;
}

Planner::Planner(const kinematics::KinematicModel& model, const geometry::ObstacleSet& obstacles,
                 double clearance, PlannerOptions options)
    : model_(model), obstacles_(obstacles), clearance_(clearance), options_(std::move(options)) {}

PlanResult Planner::plan(const Eigen::Vector3d& target_W) const {
  const auto started = std::chrono::steady_clock::now();
  PlanResult result;
  result.method = options_.method;
  result.target = target_W;

  const CostFunction cost(model_, obstacles_, options_.spacing, options_.barrier_distance);
  const Bounds bounds = detail::configurationBounds(model_);
  detail::SolveContext context{model_, cost, bounds, target_W, options_, std::nullopt};
  if (options_.time_limit > 0.0)
    context.deadline = started + std::chrono::duration_cast<detail::Clock::duration>(
                                     std::chrono::duration<double>(options_.time_limit));
  ValidationOptions vopts;
  vopts.tolerance = options_.tolerance;
  vopts.clearance = clearance_;
  vopts.spacing = options_.spacing;
  vopts.accuracy = options_.validation_tolerance;

  bool have_valid = false, have_attempt = false;
  Attempt best_valid, best_failed;
  bool timed_out = false;
  for (int r = 0; r < options_.restarts && !timed_out; ++r) {
    Attempt attempt;
    detail::SolveOutcome solved = detail::paperSolve(context, initialConfiguration(model_, options_, r));
    result.evaluations += solved.evaluations;
    timed_out = solved.timed_out || context.pastDeadline();
    attempt.q = std::move(solved.q);
    attempt.report = validate(model_, obstacles_, attempt.q, target_W, vopts);
    attempt.cost = cost.cost(attempt.q);
    ++result.restarts;
    result.outcomes.push_back({attempt.q, attempt.report.valid, attempt.cost,
                               attempt.report.tip_error, attempt.report.min_clearance});
    if (attempt.report.valid) {
      ++result.valid_restarts;
      if (!have_valid || attempt.cost < best_valid.cost) best_valid = attempt;
      have_valid = true;
    } else if (!have_attempt || betterFailure(attempt, best_failed)) {
      best_failed = attempt;
      have_attempt = true;
    }
  }

  const Attempt* chosen = have_valid ? &best_valid : (have_attempt ? &best_failed : nullptr);
  if (chosen != nullptr) {
    result.q = chosen->q;
    result.tip = chosen->report.tip;
    result.tip_error = chosen->report.tip_error;
    result.cost = chosen->cost;
    result.min_clearance = chosen->report.min_clearance;
    result.closest_obstacle = chosen->report.closest_obstacle;
  }
  if (have_valid) {
    result.status = PlanStatus::kSuccess;
  } else {
    result.status = PlanStatus::kFailed;
    const std::string ran = timed_out ? "time limit of " + formatSeconds(options_.time_limit) +
                                            " s reached after " + std::to_string(result.restarts) +
                                            " of " + std::to_string(options_.restarts) + " restarts"
                                      : "no valid plan in " + std::to_string(result.restarts) +
                                            " restarts";
    result.reason = chosen == nullptr ? ran : ran + "; best attempt: " + chosen->report.reason;
  }
  result.time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return result;
}

}  // namespace cannula::planner
