/// @file
/// Analytic sphere obstacle.
#pragma once

#include "cannula/geometry/obstacle.h"

namespace cannula::geometry {

/// Ball of radius `radius` (scene units, >= 0) about `center_W`.
class Sphere final : public Obstacle {
 public:
  Sphere(const Eigen::Vector3d& center_W, double radius) : center_W_(center_W), radius_(radius) {}

  /// |p - c| - r.
  double signedDistance(const Eigen::Vector3d& p_W) const override;
  /// Nearest point c + r (p - c)/|p - c|; at the centre the gradient is zero
  /// and the nearest point is taken along +x.
  DistanceResult distance(const Eigen::Vector3d& p_W) const override;
  /// Always the full answer (nothing to save), primitive_id 0.
  DistanceResult distance(const Eigen::Vector3d& p_W,
                          const DistanceRequest& request) const override;
  Aabb bounds() const override;
  ObstacleKind kind() const override { return ObstacleKind::kSphere; }

  const Eigen::Vector3d& center() const { return center_W_; }
  double radius() const { return radius_; }

 private:
  Eigen::Vector3d center_W_;
  double radius_;
};

}  // namespace cannula::geometry
