/// @file
/// The complement of an obstacle: a lumen (`"free_inside": true`, CONTRACT
/// section 8) whose free space is inside the surface.
#pragma once

#include <memory>

#include "cannula/geometry/obstacle.h"

namespace cannula::geometry {

/// Everything outside `inner`: the signed distance negated (so it is still
/// 1-Lipschitz, negative outside the inner solid and positive inside it),
/// gradients negated, nearest points the inner's. Its boundary is the
/// inner's, so bounds() is the inner's box; but it fills all space outside
/// that box, so it is not boundedByBox(). A distance field of the inner
/// solid stands in for it the same way: ComplementObstacle(field).
///
/// Thread safety: as the inner obstacle (immutable; const queries).
class ComplementObstacle final : public Obstacle {
 public:
  /// Throws std::invalid_argument for a null inner obstacle.
  explicit ComplementObstacle(std::shared_ptr<const Obstacle> inner);

  double signedDistance(const Eigen::Vector3d& p_W) const override;
  DistanceResult distance(const Eigen::Vector3d& p_W) const override;
  /// The inner obstacle's exact distance: its early stop is for far points
  /// outside it, which are deep inside the complement, so an upper bound
  /// cannot be passed on (the contract allows ignoring it).
  DistanceResult distance(const Eigen::Vector3d& p_W,
                          const DistanceRequest& request) const override;
  Aabb bounds() const override { return inner_->bounds(); }
  bool boundedByBox() const override { return false; }
  /// The inner solid's boundary, as drawn and exported (wound as the file's).
  std::optional<TriangleMesh> boundaryMesh() const override { return inner_->boundaryMesh(); }
  /// The inner obstacle's kind (a lumen from a mesh file is a "mesh").
  ObstacleKind kind() const override { return inner_->kind(); }

  const Obstacle& inner() const { return *inner_; }
  const std::shared_ptr<const Obstacle>& innerPointer() const { return inner_; }

 private:
  std::shared_ptr<const Obstacle> inner_;
};

}  // namespace cannula::geometry
