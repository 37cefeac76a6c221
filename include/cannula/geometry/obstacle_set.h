/// @file
/// The scene's obstacles. The cost sums over obstacles, so the set answers
/// per-obstacle distances.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <vector>

#include "cannula/geometry/obstacle.h"

namespace cannula::geometry {

/// An immutable list of shared, immutable obstacles. Const queries are safe to
/// call from several threads at once.
class ObstacleSet {
 public:
  ObstacleSet() = default;
  explicit ObstacleSet(std::vector<std::shared_ptr<const Obstacle>> obstacles)
      : obstacles_(std::move(obstacles)) {}

  std::size_t size() const { return obstacles_.size(); }
  bool empty() const { return obstacles_.empty(); }
  const Obstacle& operator[](std::size_t i) const { return *obstacles_[i]; }
  const std::vector<std::shared_ptr<const Obstacle>>& obstacles() const { return obstacles_; }

  /// Writes obstacle j's signed distance of p_W to out[j]; out must hold size() values.
  void signedDistances(const Eigen::Vector3d& p_W, double* out) const;

  /// The smallest signed distance over all obstacles (+inf for an empty set).
  double minSignedDistance(const Eigen::Vector3d& p_W) const;

 private:
  std::vector<std::shared_ptr<const Obstacle>> obstacles_;
};

}  // namespace cannula::geometry
