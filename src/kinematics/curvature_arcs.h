// Private to the kinematics library: the arc of a constant curvature vector
// in a torsion-free frame, as the physical models chain them.
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "cannula/kinematics/backbone.h"

namespace cannula::kinematics::detail {

inline Eigen::Matrix3d rotZ(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3d R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}

/// The bending direction phi of curvature vector u = (u_x, u_y) in frame
/// coordinates: the arc bends toward Rz(phi) x, phi = atan2(-u_x, u_y)
/// (0 for u = 0).
inline double bendingDirection(const Eigen::Vector2d& u) {
  return u.x() != 0.0 || u.y() != 0.0 ? std::atan2(-u.x(), u.y()) : 0.0;
}

/// The arc of length `length` with curvature vector u, starting at `p` in
/// the torsion-free frame F (world axes); `phi` receives its direction.
inline Arc curvatureArc(const Eigen::Matrix3d& F, const Eigen::Vector3d& p,
                        const Eigen::Vector2d& u, double length, double& phi) {
  phi = bendingDirection(u);
  Arc arc;
  arc.R_WS = F * rotZ(phi);
  arc.p_WS = p;
  arc.curvature = u.norm();
  arc.length = length;
  return arc;
}

/// The torsion-free frame at the end of `arc` made by curvatureArc(.., phi).
inline Eigen::Matrix3d frameAfter(const Arc& arc, double phi) {
  return arc.frame(arc.length) * rotZ(-phi);
}

}  // namespace cannula::kinematics::detail
