#include <memory>

#include "cannula/core/math.h"
#include "solvers.h"

namespace cannula::planner::detail {

Bounds configurationBounds(const kinematics::KinematicModel& model) {
  const auto n = static_cast<Eigen::Index>(model.dof());
  Bounds b{Eigen::VectorXd(n), Eigen::VectorXd(n), Eigen::Matrix<bool, Eigen::Dynamic, 1>(n), {}};
  for (std::size_t i = 0; i < model.tubeCount(); ++i) {
    const Eigen::Index l = kinematics::lengthIndex(i), r = kinematics::rotationIndex(i);
    b.lower[l] = model.tube(i).min_length;
    b.upper[l] = model.tube(i).max_length;
    b.periodic[l] = false;
    b.lower[r] = 0.0;
    b.upper[r] = kTwoPi;
    b.periodic[r] = true;
  }
  if (model.constraintMatrix().rows() > 0)
    b.feasible = [&model](Eigen::VectorXd& x) { model.project(x); };
  return b;
}

SolveOutcome paperSolve(const SolveContext& context, Eigen::VectorXd q) {
  const PlannerOptions& options = context.options;
  const kinematics::KinematicModel& model = context.model;
  GradientDescentOptions gd;
  gd.initial_step = options.initial_step;
  gd.armijo_sigma = options.armijo_sigma;
  gd.max_iterations = options.max_iterations;
  gd.function_tolerance = options.function_tolerance;
  gd.gradient_step.resize(q.size());
  for (std::size_t i = 0; i < model.tubeCount(); ++i) {
    gd.gradient_step[kinematics::lengthIndex(i)] = options.gradient_step;             // scene units
    gd.gradient_step[kinematics::rotationIndex(i)] = options.gradient_step_rotation;  // radians
  }
  SolveOutcome outcome;
  std::function<bool(const Eigen::VectorXd&)> stop;
  if (context.deadline) stop = [&](const Eigen::VectorXd&) { return context.pastDeadline(); };
  double mu = options.mu0;
  const double mu_max = options.mu0 * options.mu_max_factor;
  // Scratch reused by every evaluation of this solve (one thread).
  const std::unique_ptr<kinematics::KinematicModel::Workspace> model_workspace =
      model.makeWorkspace();
  CostFunction::Workspace cost_workspace = context.cost.makeWorkspace();
  kinematics::Backbone backbone;
  for (int k = 0; k < options.max_penalty_iterations; ++k) {
    auto objective = [&](const Eigen::VectorXd& x) {
      model.backbone(x, *model_workspace, backbone);
      return context.cost.cost(backbone, cost_workspace) +
             mu * (backbone.tip() - context.target).norm();
    };
    const GradientDescentSummary summary = gradientDescent(objective, context.bounds, q, gd, stop);
    outcome.evaluations += summary.evaluations;
    if (summary.termination == Termination::kStoppedByCallback) {
      outcome.timed_out = true;
      break;
    }
    if ((model.tip(q) - context.target).norm() <= options.tolerance) break;
    mu = std::min(mu * options.beta, mu_max);
  }
  outcome.q = std::move(q);
  return outcome;
}

}  // namespace cannula::planner::detail
