#include "cannula/kinematics/kinematic_model.h"

#include <cassert>
#include <cmath>

namespace cannula::kinematics {

CircularArcModel::CircularArcModel(std::vector<Tube> tubes, BasePose base)
    : tubes_(std::move(tubes)), base_(std::move(base)) {}

Backbone CircularArcModel::backbone(const Configuration& q) const {
  assert(static_cast<std::size_t>(q.size()) == dof());
  std::vector<Arc> arcs;
  arcs.reserve(tubes_.size());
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
    p = arc.point(arc.length);
    R = arc.frame(arc.length);
    arcs.push_back(arc);
  }
  return Backbone(std::move(arcs), R, p);
}

}  // namespace cannula::kinematics
