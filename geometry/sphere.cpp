#include "cannula/geometry/sphere.h"

namespace cannula::geometry {

double Sphere::signedDistance(const Eigen::Vector3d& p_W) const {
  return (p_W - center_W_).norm() - radius_;
}

DistanceResult Sphere::distance(const Eigen::Vector3d& p_W) const {
  return distance(p_W, DistanceRequest::full());
}

DistanceResult Sphere::distance(const Eigen::Vector3d& p_W, const DistanceRequest&) const {
  DistanceResult result;
  const Eigen::Vector3d offset = p_W - center_W_;
  const double norm = offset.norm();
  result.distance = norm - radius_;
  if (norm > 0.0) {
    result.gradient_W = offset / norm;
    result.nearest_W = center_W_ + radius_ * result.gradient_W;
  } else {
    result.nearest_W = center_W_ + Eigen::Vector3d(radius_, 0.0, 0.0);
  }
  result.has_nearest = true;
  result.has_gradient = true;
  result.primitive_id = 0;
  return result;
}

Aabb Sphere::bounds() const {
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(radius_);
  return {center_W_ - r, center_W_ + r};
}

}  // namespace cannula::geometry
