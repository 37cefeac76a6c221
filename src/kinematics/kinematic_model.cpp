#include "cannula/kinematics/kinematic_model.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <stdexcept>
#include <string>

namespace cannula::kinematics {

void checkConfigurationSize(const Configuration& q, std::size_t tubes, const char* where) {
  if (static_cast<std::size_t>(q.size()) == 2 * tubes) return;
  throw std::invalid_argument(std::string(where) + ": a configuration of " +
                              std::to_string(q.size()) + " values, expected " +
                              std::to_string(2 * tubes) + " (a length and a rotation per tube)");
}

std::unique_ptr<KinematicModel::Workspace> KinematicModel::makeWorkspace() const {
  return std::make_unique<Workspace>();
}

void KinematicModel::backbone(const Configuration& q, Workspace&, Backbone& out) const {
  out = backbone(q);
}

void KinematicModel::backboneNear(const Configuration& q, const Configuration&,
                                  Workspace& workspace, Backbone& out) const {
  backbone(q, workspace, out);
}

const BackboneDerivatives* KinematicModel::derivatives(const Configuration&, const Backbone&,
                                                       Workspace&) const {
  return nullptr;
}

void KinematicModel::tipAndJacobian(const Configuration& q, double length_scale, Workspace&,
                                    Eigen::Vector3d& tip_W, PointJacobian& J) const {
  tip_W = tip(q);
  J.resize(3, q.size());
  Configuration x;
  centralDifferences(
      q, length_scale, x, [&](const Configuration& at) -> Eigen::Vector3d { return tip(at); },
      [&](Eigen::Index i, const Eigen::Vector3d& d) { J.col(i) = d; });
}

PointJacobian KinematicModel::tipJacobian(const Configuration& q, double length_scale) const {
  const std::unique_ptr<Workspace> workspace = makeWorkspace();
  Eigen::Vector3d tip_W;
  PointJacobian J;
  tipAndJacobian(q, length_scale, *workspace, tip_W, J);
  return J;
}

std::vector<double> KinematicModel::translations(const Configuration&) const { return {}; }

std::unique_ptr<KinematicModel> KinematicModel::withBase(const BasePose&) const { return nullptr; }

std::unique_ptr<KinematicModel> CircularArcModel::withBase(const BasePose& base) const {
  return std::make_unique<CircularArcModel>(tubes_, base);
}

const Eigen::MatrixXd& KinematicModel::constraintMatrix() const {
  static const Eigen::MatrixXd none;
  return none;
}

const Eigen::VectorXd& KinematicModel::constraintBound() const {
  static const Eigen::VectorXd none;
  return none;
}

void KinematicModel::project(Configuration& q) const {
  checkConfigurationSize(q, tubeCount(), "KinematicModel::project");
  for (std::size_t i = 0; i < tubeCount(); ++i)
    length(q, i) = std::min(std::max(length(q, i), tube(i).min_length), tube(i).max_length);
}

Eigen::Index KinematicModel::violatedConstraint(const Configuration& q, double slack) const {
  const Eigen::MatrixXd& A = constraintMatrix();
  const Eigen::VectorXd& b = constraintBound();
  for (Eigen::Index r = 0; r < A.rows(); ++r)
    if (!(A.row(r).dot(q) <= b[r] + slack)) return r;
  return -1;
}

namespace {

struct ArcWorkspace final : KinematicModel::Workspace {
  Backbone backbone;
  BackboneJacobian jacobian;
};

ArcWorkspace& arcWorkspace(KinematicModel::Workspace& workspace) {
  // Only CircularArcModel::makeWorkspace() makes these (the interface's contract).
  assert(dynamic_cast<ArcWorkspace*>(&workspace) != nullptr);
  return static_cast<ArcWorkspace&>(workspace);
}

}  // namespace

CircularArcModel::CircularArcModel(std::vector<Tube> tubes, BasePose base)
    : tubes_(std::move(tubes)), base_(std::move(base)) {}

Backbone CircularArcModel::backbone(const Configuration& q) const {
  Backbone out;
  ArcWorkspace unused;
  backbone(q, unused, out);
  return out;
}

void CircularArcModel::backbone(const Configuration& q, Workspace&, Backbone& out) const {
  checkConfigurationSize(q, tubes_.size(), "CircularArcModel::backbone");
  out.clear();
  out.reserve(tubes_.size());
  Eigen::Matrix3d R = base_.R_WB;
  Eigen::Vector3d p = base_.p_WB;
  double previous = 0.0;
  for (std::size_t i = 0; i < tubes_.size(); ++i) {
    const double theta = rotation(q, i);
    const double c = std::cos(theta - previous), s = std::sin(theta - previous);
    Eigen::Matrix3d Rz;
    Rz << c, -s, 0, s, c, 0, 0, 0, 1;
    R = R * Rz;
    previous = theta;
    Arc arc;
    arc.R_WS = R;
    arc.p_WS = p;
    arc.curvature = tubes_[i].curvature;
    arc.length = length(q, i);
    arc.tube = i;
    p = arc.point(arc.length);
    R = arc.frame(arc.length);
    out.appendArc(arc);
  }
  out.setTip(R, p);
}

std::unique_ptr<KinematicModel::Workspace> CircularArcModel::makeWorkspace() const {
  return std::make_unique<ArcWorkspace>();
}

const BackboneDerivatives* CircularArcModel::derivatives(const Configuration&,
                                                         const Backbone& backbone,
                                                         Workspace& workspace) const {
  ArcWorkspace& w = arcWorkspace(workspace);
  w.jacobian.assign(backbone);
  return &w.jacobian;
}

void CircularArcModel::tipAndJacobian(const Configuration& q, double, Workspace& workspace,
                                      Eigen::Vector3d& tip_W, PointJacobian& J) const {
  ArcWorkspace& w = arcWorkspace(workspace);
  backbone(q, w, w.backbone);
  tip_W = w.backbone.tip();
  w.jacobian.assign(w.backbone);
  w.jacobian.tip(J);
}

}  // namespace cannula::kinematics
