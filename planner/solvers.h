// Local solvers behind planner.method, one per method. Private to the planner
// library: Planner::plan runs one per restart and validates what it returns.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <optional>

#include "cannula/kinematics/kinematic_model.h"
#include "cannula/planner/cost.h"
#include "cannula/planner/gradient_descent.h"
#include "cannula/planner/options.h"

namespace cannula::planner::detail {

/// What every solver sees for one restart.
struct SolveContext {
  const kinematics::KinematicModel& model;
  const CostFunction& cost;
  const Bounds& bounds;
  const Eigen::Vector3d& target;
  const PlannerOptions& options;
  /// The options' clock, in seconds (Planner::plan resolves the default).
  std::function<double()> now;
  std::optional<double> deadline;  ///< the target's time limit on `now`, if any

  bool pastDeadline() const { return deadline && now() >= *deadline; }
};

struct SolveOutcome {
  Eigen::VectorXd q;
  long evaluations = 0;
  bool timed_out = false;  ///< stopped by the deadline
};

/// Box bounds of q: lengths in [min_length, max_length], rotations periodic in [0, 2pi).
Bounds configurationBounds(const kinematics::KinematicModel& model);

/// The seed paper's penalty method: gradient descent with a numeric gradient
/// and Armijo's rule on c(q) + mu |f(q) - target| for mu = mu0, beta mu0, ...
/// (capped), until the tip is within tolerance.
SolveOutcome paperSolve(const SolveContext& context, Eigen::VectorXd q0);

/// The "sqp" method: min c(q) subject to f(q) = target (each coordinate
/// within tip_fraction * tolerance / sqrt(3)) and the length bounds, by
/// NLopt's SLSQP with closed-form gradients; rotations unbounded during the
/// solve, wrapped into [0, 2pi) at the end.
SolveOutcome sqpSolve(const SolveContext& context, Eigen::VectorXd q0);

}  // namespace cannula::planner::detail
