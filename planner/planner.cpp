#include "cannula/planner/planner.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <random>

#include "cannula/planner/cost.h"
#include "cannula/planner/gradient_descent.h"
#include "cannula/planner/validation.h"

namespace cannula::planner {

namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;

// Uniform in [0, 1) from the top 53 bits: the same on every standard library,
// unlike std::uniform_real_distribution.
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

Bounds configurationBounds(const kinematics::KinematicModel& model) {
  const auto n = static_cast<Eigen::Index>(model.dof());
  Bounds b{Eigen::VectorXd(n), Eigen::VectorXd(n), Eigen::Matrix<bool, Eigen::Dynamic, 1>(n)};
  for (std::size_t i = 0; i < model.tubeCount(); ++i) {
    b.lower[2 * i] = model.tube(i).min_length;
    b.upper[2 * i] = model.tube(i).max_length;
    b.periodic[2 * i] = false;
    b.lower[2 * i + 1] = 0.0;
    b.upper[2 * i + 1] = kTwoPi;
    b.periodic[2 * i + 1] = true;
  }
  return b;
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

// The paper's penalty method for one restart: gradient descent on
// c(q) + mu |f(q) - target| for mu = mu0, beta mu0, ... (capped), until the tip
// is within tolerance.
Eigen::VectorXd paperSolve(const kinematics::KinematicModel& model, const CostFunction& cost,
                           const Bounds& bounds, const Eigen::Vector3d& target,
                           const PlannerOptions& options, Eigen::VectorXd q, long& evaluations) {
  GradientDescentOptions gd;
  gd.initial_step = options.initial_step;
  gd.armijo_sigma = options.armijo_sigma;
  gd.max_iterations = options.max_iterations;
  gd.function_tolerance = options.function_tolerance;
  gd.gradient_step.resize(q.size());
  for (std::size_t i = 0; i < model.tubeCount(); ++i) {
    gd.gradient_step[2 * i] = options.gradient_step;       // length, scene units
    gd.gradient_step[2 * i + 1] = options.gradient_step_rotation;  // radians
  }
  double mu = options.mu0;
  const double mu_max = options.mu0 * options.mu_max_factor;
  for (int k = 0; k < options.max_penalty_iterations; ++k) {
    auto objective = [&](const Eigen::VectorXd& x) {
      const kinematics::Backbone backbone = model.backbone(x);
      return cost.cost(backbone) + mu * (backbone.tip() - target).norm();
    };
    const GradientDescentSummary summary = gradientDescent(objective, bounds, q, gd);
    evaluations += summary.evaluations;
    if ((model.tip(q) - target).norm() <= options.tolerance) break;
    mu = std::min(mu * options.beta, mu_max);
  }
  return q;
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
  const Bounds bounds = configurationBounds(model_);
  ValidationOptions vopts;
  vopts.tolerance = options_.tolerance;
  vopts.clearance = clearance_;
  vopts.spacing = options_.spacing;
  vopts.accuracy = options_.validation_tolerance;

  bool have_valid = false, have_attempt = false;
  Attempt best_valid, best_failed;
  for (int r = 0; r < options_.restarts; ++r) {
    Attempt attempt;
    attempt.q = paperSolve(model_, cost, bounds, target_W, options_,
                           initialConfiguration(model_, options_, r), result.evaluations);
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
    result.reason = chosen == nullptr
                        ? "no restarts were run (planner.restarts is 0)"
                        : "no valid plan in " + std::to_string(result.restarts) +
                              " restarts; best attempt: " + chosen->report.reason;
  }
  result.time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return result;
}

}  // namespace cannula::planner
