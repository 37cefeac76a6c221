#include "cannula/planner/cost.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "far_field.h"

namespace cannula::planner {

double barrierPotential(double d, double eps) { return detail::barrier(d, eps); }

double barrierDerivative(double d, double eps) { return detail::barrierSlope(d, eps); }

CostFunction::CostFunction(const kinematics::KinematicModel& model,
                           const geometry::ObstacleSet& obstacles, double spacing,
                           double barrier_distance)
    : model_(model),
      obstacles_(obstacles),
      spacing_(spacing),
      barrier_distance_(barrier_distance),
      exact_(std::make_shared<const detail::ExactTerms>(obstacles)) {}

CostFunction::CostFunction(const kinematics::KinematicModel& model,
                           const geometry::ObstacleSet& obstacles, double spacing,
                           double barrier_distance, const FarFieldApproximation& far_field)
    : CostFunction(model, obstacles, spacing, barrier_distance) {
  if (far_field.opening > 0.0 && obstacles.size() >= far_field.min_obstacles)
    far_field_ =
        std::make_shared<const detail::FarField>(obstacles, far_field.opening, barrier_distance);
}

CostFunction::Workspace::Workspace(Workspace&&) noexcept = default;
CostFunction::Workspace& CostFunction::Workspace::operator=(Workspace&&) noexcept = default;
CostFunction::Workspace::~Workspace() = default;

CostFunction::Workspace CostFunction::makeWorkspace() const {
  Workspace workspace;
  workspace.model_ = &model_;
  workspace.model_workspace_ = model_.makeWorkspace();
  return workspace;
}

double CostFunction::cost(const kinematics::Backbone& backbone) const {
  if (obstacles_.empty()) return 0.0;
  return costOfPoints(backbone.sample(spacing_), nullptr);
}

double CostFunction::cost(const kinematics::Backbone& backbone, Workspace& workspace) const {
  if (obstacles_.empty()) return 0.0;
  backbone.sample(spacing_, workspace.points_);
  return costOfPoints(workspace.points_, &workspace);
}

void CostFunction::checkWorkspace(const Workspace& workspace) const {
  if (workspace.model_ != &model_)
    throw std::invalid_argument(
        "CostFunction: a workspace made by the makeWorkspace() of a cost of another model");
}

double CostFunction::cost(const kinematics::Configuration& q, Workspace& workspace) const {
  return costOf(q, std::numeric_limits<double>::infinity(), workspace, "CostFunction::cost");
}

double CostFunction::costAtMost(const kinematics::Configuration& q, double bound,
                                Workspace& workspace) const {
  return costOf(q, bound, workspace, "CostFunction::costAtMost");
}

double CostFunction::costOf(const kinematics::Configuration& q, double bound, Workspace& workspace,
                            const char* caller, const kinematics::Configuration* near) const {
  kinematics::checkConfigurationSize(q, model_.tubeCount(), caller);
  checkWorkspace(workspace);
  workspace.derivatives_ = nullptr;
  workspace.tip_jacobian_valid_ = false;
  if (near != nullptr)
    model_.backboneNear(q, *near, *workspace.model_workspace_, workspace.backbone_);
  else
    model_.backbone(q, *workspace.model_workspace_, workspace.backbone_);
  if (obstacles_.empty()) return 0.0 <= bound ? 0.0 : std::numeric_limits<double>::infinity();
  workspace.backbone_.sample(spacing_, workspace.points_);
  return costOfPoints(workspace.points_, &workspace, bound);
}

double CostFunction::costOfPoints(const std::vector<kinematics::BackbonePoint>& points,
                                  Workspace* workspace, double bound) const {
  // Through the far field, the sum at every point first (a group of points
  // at a time), then the same weighted sum in the same order.
  std::vector<Eigen::Vector3d> own_points;
  std::vector<double> own_values;
  std::vector<Eigen::Vector3d>& at = workspace != nullptr ? workspace->arc_points_ : own_points;
  std::vector<double>& values = workspace != nullptr ? workspace->values_ : own_values;
  if (far_field_ != nullptr) {
    at.resize(points.size());
    values.resize(points.size());
    for (std::size_t k = 0; k < points.size(); ++k) at[k] = points[k].p_W;
    far_field_->potentials(at.data(), at.size(), values.data());
  }
  // The total weight first, in the same order as ever, so the mean is the
  // same number however early the sum may stop. Every term is non-negative
  // (barrierPotential and the far field's clamped expansion are), and
  // rounding is monotone, so a partial mean above bound ends above it.
  double total_weight = 0.0;
  for (const auto& point : points) total_weight += point.weight;
  const bool bounded = bound < std::numeric_limits<double>::infinity();
  double sum = 0.0;
  for (std::size_t k = 0; k < points.size(); ++k) {
    const kinematics::BackbonePoint& point = points[k];
    const double at_point =
        far_field_ != nullptr ? values[k] : exact_->potentialSum(point.p_W, barrier_distance_);
    sum += point.weight * at_point;
    if (bounded && sum / total_weight > bound) return std::numeric_limits<double>::infinity();
  }
  return sum / total_weight;
}

namespace {

using detail::PointPotential;

// Sum over obstacles of barrierPotential(d(p)) and its gradient in p: exact,
// or through the far field when there is one.
PointPotential pointPotential(const detail::FarField* far_field, const detail::ExactTerms& exact,
                              const Eigen::Vector3d& p, double eps, double fd_step) {
  if (far_field != nullptr) return far_field->potentialAndGradient(p, fd_step);
  return exact.sum(p, eps, fd_step);
}

}  // namespace

double CostFunction::evaluate(const kinematics::Configuration& q, Eigen::VectorXd* gradient) const {
  if (gradient == nullptr) return cost(q);
  Workspace workspace = makeWorkspace();
  return evaluate(q, gradient, workspace);
}

double CostFunction::numericGradient(const kinematics::Configuration& q, Eigen::VectorXd& gradient,
                                     Workspace& workspace) const {
  // No closed-form derivatives from the model: forward differences of c(q),
  // and of the tip f(q) from the same backbones (the tip constraint's
  // Jacobian, differencedTipJacobian()). One solve per coordinate beyond q's
  // own, where central differences take two: on a model that solves for its
  // backbone (cosserat) that is most of the planner's time, and the model's
  // own tolerance bounds either's accuracy. q first, so the model may solve
  // the points about it from q's solution (KinematicModel::backboneNear);
  // its backbone is kept aside meanwhile, for Workspace::backbone().
  const double inf = std::numeric_limits<double>::infinity();
  const double c = costOf(q, inf, workspace, "CostFunction::evaluate");
  std::swap(workspace.backbone_, workspace.centre_);
  const Eigen::Vector3d tip = workspace.centre_.tip();
  workspace.tip_jacobian_.resize(3, q.size());
  workspace.x_ = q;
  for (Eigen::Index i = 0; i < q.size(); ++i) {
    const double h = kinematics::differenceStep(i, spacing_);
    workspace.x_[i] = q[i] + h;
    const double c_at = costOf(workspace.x_, inf, workspace, "CostFunction::evaluate", &q);
    workspace.x_[i] = q[i];
    gradient[i] = (c_at - c) / h;
    workspace.tip_jacobian_.col(i) = (workspace.backbone_.tip() - tip) / h;
  }
  std::swap(workspace.backbone_, workspace.centre_);
  workspace.tip_jacobian_valid_ = true;
  return c;
}

double CostFunction::evaluate(const kinematics::Configuration& q, Eigen::VectorXd* gradient,
                              Workspace& workspace) const {
  kinematics::checkConfigurationSize(q, model_.tubeCount(), "CostFunction::evaluate");
  checkWorkspace(workspace);
  workspace.derivatives_ = nullptr;
  workspace.tip_jacobian_valid_ = false;
  if (gradient == nullptr) return cost(q, workspace);
  const auto n = static_cast<Eigen::Index>(model_.dof());
  gradient->setZero(n);
  if (obstacles_.empty()) {
    // No cost, but the backbone of q all the same (Workspace::backbone()).
    model_.backbone(q, *workspace.model_workspace_, workspace.backbone_);
    return 0.0;
  }
  if (!model_.hasAnalyticJacobian()) return numericGradient(q, *gradient, workspace);

  kinematics::KinematicModel::Workspace& model_workspace = *workspace.model_workspace_;
  model_.backbone(q, model_workspace, workspace.backbone_);
  const kinematics::Backbone& backbone = workspace.backbone_;
  const kinematics::BackboneDerivatives* derivatives =
      model_.derivatives(q, backbone, model_workspace);
  if (derivatives == nullptr) return numericGradient(q, *gradient, workspace);
  workspace.derivatives_ = derivatives;
  const double fd_step = 1e-3 * spacing_;
  const auto& arcs = backbone.arcs();
  std::vector<kinematics::ArcSample>& samples = workspace.samples_;
  std::vector<Eigen::Vector3d>& points = workspace.arc_points_;
  std::vector<PointPotential>& potentials = workspace.potentials_;
  // S = sum_k w_k P(p_k), W = sum_k w_k = total length, c = S / W. Arc i's
  // samples j = 0..n_i sit at fraction j / n_i and weigh h_i / 2, h_i, ...,
  // h_i, h_i / 2 with h_i = l_i / n_i; an arc's first sample is the previous
  // arc's last (the same point, the weights add up as in Backbone::sample).
  // The samples' motion enters through the model's derivatives, one call per
  // arc (BackboneJacobian sums a force and moment), and the weights' through
  // d l_i / d q.
  double S = 0.0, W = 0.0;
  PointPotential shared =
      pointPotential(far_field_.get(), *exact_, arcs.empty() ? backbone.tip() : arcs.front().p_WS,
                     barrier_distance_, fd_step);
  for (std::size_t i = 0; i < arcs.size(); ++i) {
    const kinematics::Arc& arc = arcs[i];
    const double l = arc.length > 0.0 ? arc.length : 0.0;
    const std::size_t pieces = kinematics::Backbone::samplePieces(l, spacing_);
    const double inv_n = 1.0 / static_cast<double>(pieces);
    const double h = l * inv_n;
    samples.resize(pieces + 1);
    points.resize(pieces + 1);
    potentials.resize(pieces + 1);
    kinematics::ArcSteps steps(arc, h);  // the points Backbone::sample gives
    for (std::size_t j = 0; j <= pieces; ++j, steps.next()) {
      samples[j].p_W = points[j] = steps.point();
      samples[j].tangent_W = steps.tangent();
    }
    // The sum's terms at the arc's samples after the first (the previous
    // arc's last): through the far field a group of points at a time.
    if (far_field_ != nullptr) {
      far_field_->potentialsAndGradients(points.data() + 1, pieces, fd_step, potentials.data() + 1);
    } else {
      for (std::size_t j = 1; j <= pieces; ++j)
        potentials[j] = exact_->sum(points[j], barrier_distance_, fd_step);
    }
    double d_weights = 0.0;  // sum_j d S / d w_j * d w_j / d l_i
    for (std::size_t j = 0; j <= pieces; ++j) {
      const double share = (j == 0 || j == pieces) ? 0.5 : 1.0;  // weight = share * h
      const PointPotential& here = j == 0 ? shared : potentials[j];
      const double w = share * h;
      S += w * here.value;
      W += w;
      d_weights += share * inv_n * here.value;  // d weight / d l_i
      kinematics::ArcSample& sample = samples[j];
      sample.fraction = static_cast<double>(j) * inv_n;
      sample.g_W = w * here.gradient;
      if (j == pieces) shared = here;
    }
    derivatives->addLengthGradient(i, d_weights, *gradient);
    derivatives->addSampleGradients(i, samples.data(), pieces + 1, *gradient);
  }
  if (!(W > 0.0)) {
    gradient->setZero(n);
    return shared.value;
  }
  const double c = S / W;
  // gradient holds d S / d q; d W / d q = sum_i d l_i / d q.
  for (std::size_t i = 0; i < arcs.size(); ++i) derivatives->addLengthGradient(i, -c, *gradient);
  *gradient /= W;
  return c;
}

}  // namespace cannula::planner
