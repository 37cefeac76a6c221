#include "cannula/kinematics/tube_set.h"

#include <Eigen/Geometry>
#include <cmath>

namespace cannula::kinematics {

double PhysicalTube::secondMomentOfArea() const {
  const double o2 = outer_diameter * outer_diameter, i2 = inner_diameter * inner_diameter;
  // (o^4 - i^4) as (o^2 - i^2)(o^2 + i^2): exact in sign, no cancellation.
  return 3.14159265358979323846 / 64.0 * (o2 - i2) * (o2 + i2);
}

BasePose BasePose::fromDirection(const Eigen::Vector3d& position, const Eigen::Vector3d& direction,
                                 const Eigen::Vector3d* reference) {
  const Eigen::Vector3d z = direction.normalized();
  Eigen::Vector3d ref;
  if (reference != nullptr) {
    ref = *reference;
  } else {
    // Smallest |dot| with z; strict '<' keeps the first of equal candidates (x, y, z).
    int best = 0;
    for (int axis = 1; axis < 3; ++axis)
      if (std::abs(z[axis]) < std::abs(z[best])) best = axis;
    ref = Eigen::Vector3d::Unit(best);
  }
  const Eigen::Vector3d x = (ref - ref.dot(z) * z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  BasePose pose;
  pose.p_WB = position;
  pose.R_WB.col(0) = x;
  pose.R_WB.col(1) = y;
  pose.R_WB.col(2) = z;
  return pose;
}

}  // namespace cannula::kinematics
