// The "sqp" method: min c(q) subject to f(q) = target and the length bounds,
// by NLopt's SLSQP (sequential quadratic programming with a BFGS Hessian),
// with the gradient of CostFunction::evaluate and the tip Jacobian of
// KinematicModel::tipAndJacobian (closed form where the model has one).
#include <nlopt.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "solvers.h"

namespace cannula::planner::detail {

namespace {

struct SqpData {
  explicit SqpData(const SolveContext& c)
      : context(&c), cost(c.cost.makeWorkspace()), model(c.model.makeWorkspace()) {}
  const SolveContext* context = nullptr;
  nlopt_opt opt = nullptr;
  long evaluations = 0;
  bool timed_out = false;
  // The last point each callback evaluated (empty: none yet), and what it
  // found there; reused by every callback of this solve (one thread).
  Eigen::VectorXd cost_x, g;
  double cost_value = 0.0;
  bool have_gradient = false;  // g holds the gradient at cost_x
  Eigen::VectorXd tip_x;
  Eigen::Vector3d tip;
  kinematics::PointJacobian J;
  bool have_jacobian = false;  // J holds the tip's Jacobian at tip_x
  CostFunction::Workspace cost;
  std::unique_ptr<kinematics::KinematicModel::Workspace> model;
};

// SLSQP asks for the cost alone at every line-search point, and then again,
// with its gradient, at the point the line search accepts (NLopt's mode 1,
// then mode -1 at the same x). So where the model has closed-form
// derivatives the cost alone is evaluated with its gradient too, and kept:
// the gradient call at that point copies it instead of evaluating again.
// (That gradient pass costs less than a second pass, as the backbone and the
// obstacles' terms are shared; where the line search rejects a point it is
// wasted. A gradient by finite differences costs a pass per coordinate, so there
// the cost alone stays alone.) The tip and its Jacobian are kept the same
// way.
bool sameX(const Eigen::VectorXd& kept, unsigned n, const double* x) {
  return kept.size() == static_cast<Eigen::Index>(n) && std::equal(x, x + n, kept.data());
}

double sqpObjective(unsigned n, const double* x, double* grad, void* raw) {
  auto* d = static_cast<SqpData*>(raw);
  if (d->context->pastDeadline()) {
    d->timed_out = true;
    nlopt_force_stop(d->opt);
  }
  ++d->evaluations;
  const bool kept = sameX(d->cost_x, n, x);
  if (kept && (grad == nullptr || d->have_gradient)) {
    if (grad != nullptr) Eigen::Map<Eigen::VectorXd>(grad, n) = d->g;
    return d->cost_value;
  }
  if (!kept) d->cost_x = Eigen::Map<const Eigen::VectorXd>(x, n);
  d->have_gradient = grad != nullptr || d->context->cost.model().hasAnalyticJacobian();
  d->cost_value = d->context->cost.evaluate(d->cost_x, d->have_gradient ? &d->g : nullptr, d->cost);
  if (grad != nullptr) Eigen::Map<Eigen::VectorXd>(grad, n) = d->g;
  return d->cost_value;
}

void sqpTip(unsigned m, double* result, unsigned n, const double* x, double* grad, void* raw) {
  auto* d = static_cast<SqpData*>(raw);
  const bool kept = sameX(d->tip_x, n, x);
  if (!kept || (grad != nullptr && !d->have_jacobian)) {
    if (!kept) d->tip_x = Eigen::Map<const Eigen::VectorXd>(x, n);
    const SolveContext& c = *d->context;
    // The objective was just evaluated here (NLopt asks for it first): its
    // backbone gives the tip, and its derivatives (closed form, or the
    // forward differences its gradient took) the Jacobian.
    const bool objective_here = sameX(d->cost_x, n, x) && &c.cost.model() == &c.model &&
                                c.cost.spacing() == c.options.spacing;
    const kinematics::BackboneDerivatives* derivatives = d->cost.derivatives();
    const kinematics::PointJacobian* differenced = d->cost.differencedTipJacobian();
    if (objective_here && (derivatives != nullptr || differenced != nullptr)) {
      d->tip = d->cost.backbone().tip();
      if (derivatives != nullptr) {
        d->J = derivatives->tip();
      } else {
        d->J = *differenced;
      }
      d->have_jacobian = true;
    } else if (objective_here && grad == nullptr) {
      // The tip alone: no Jacobian until a call asks for one.
      d->tip = d->cost.backbone().tip();
      d->have_jacobian = false;
    } else {
      // Lengths are differenced (when the model has no closed form) with
      // step 1e-4 * spacing.
      c.model.tipAndJacobian(d->tip_x, c.options.spacing, *d->model, d->tip, d->J);
      d->have_jacobian = true;
    }
  }
  for (unsigned r = 0; r < m; ++r) {
    result[r] = d->tip[r] - d->context->target[r];
    // NLopt wants row r, column c at grad[r * n + c].
    if (grad != nullptr)
      for (unsigned c = 0; c < n; ++c) grad[r * n + c] = d->J(r, c);
  }
}

// The model's linear constraints A q <= b, as NLopt's A x - b <= 0.
void sqpLinear(unsigned m, double* result, unsigned n, const double* x, double* grad, void* raw) {
  const kinematics::KinematicModel& model = static_cast<SqpData*>(raw)->context->model;
  const Eigen::MatrixXd& A = model.constraintMatrix();
  const Eigen::VectorXd& b = model.constraintBound();
  const Eigen::Map<const Eigen::VectorXd> q(x, n);
  for (unsigned r = 0; r < m; ++r) {
    result[r] = A.row(r).dot(q) - b[r];
    if (grad != nullptr)
      for (unsigned c = 0; c < n; ++c) grad[r * n + c] = A(r, c);
  }
}

}  // namespace

SolveOutcome sqpSolve(const SolveContext& context, Eigen::VectorXd q) {
  const PlannerOptions& options = context.options;
  const auto n = static_cast<unsigned>(q.size());
  // Lengths keep their bounds; rotations are periodic, so they are left
  // unbounded during the solve and wrapped afterwards.
  std::vector<double> lower(n), upper(n);
  for (unsigned i = 0; i < n; ++i) {
    const bool rotation = context.bounds.periodic[i];
    lower[i] = rotation ? -HUGE_VAL : context.bounds.lower[i];
    upper[i] = rotation ? HUGE_VAL : context.bounds.upper[i];
  }
  context.bounds.project(q);  // a feasible start (box and constraints)
  std::vector<double> x(q.data(), q.data() + n);

  nlopt_opt opt = nlopt_create(NLOPT_LD_SLSQP, n);
  SqpData data(context);
  data.opt = opt;
  nlopt_set_lower_bounds(opt, lower.data());
  nlopt_set_upper_bounds(opt, upper.data());
  nlopt_set_min_objective(opt, sqpObjective, &data);
  // Each tip coordinate within tip_fraction * tolerance / sqrt(3), so the
  // distance is within tip_fraction * tolerance.
  const double per_axis = options.tip_fraction * options.tolerance / std::sqrt(3.0);
  const double tolerances[3] = {per_axis, per_axis, per_axis};
  nlopt_add_equality_mconstraint(opt, 3, sqpTip, &data, tolerances);
  const auto rows = static_cast<unsigned>(context.model.constraintMatrix().rows());
  if (rows > 0) {
    const std::vector<double> zero(rows, 0.0);
    nlopt_add_inequality_mconstraint(opt, rows, sqpLinear, &data, zero.data());
  }
  nlopt_set_ftol_rel(opt, options.cost_settle);
  nlopt_set_maxeval(opt, options.sqp_evaluations);
  double value = 0.0;
  // Any outcome (converged, evaluation limit, roundoff, forced stop) leaves
  // NLopt's best point in x; the planner validates whatever comes back.
  const std::vector<double> start = x;
  nlopt_optimize(opt, x.data(), &value);
  nlopt_destroy(opt);
  // A failed solve can leave non-finite numbers behind: report the start then.
  if (!std::all_of(x.begin(), x.end(), [](double v) { return std::isfinite(v); })) x = start;

  for (unsigned i = 0; i < n; ++i) {
    q[i] = x[i];
    if (!context.bounds.periodic[i]) continue;
    const double span = context.bounds.upper[i] - context.bounds.lower[i];
    double r = std::fmod(q[i] - context.bounds.lower[i], span);
    if (r < 0.0) r += span;
    if (r >= span) r = 0.0;
    q[i] = context.bounds.lower[i] + r;
  }
  // SLSQP meets linear constraints to rounding: move back onto them exactly.
  if (rows > 0) context.model.project(q);
  SolveOutcome outcome;
  outcome.evaluations = data.evaluations;
  outcome.timed_out = data.timed_out;
  outcome.q = std::move(q);
  return outcome;
}

}  // namespace cannula::planner::detail
