// Private to the planner library: the Barnes-Hut far field of the cost's sum
// over obstacles (see CostFunction's header for the bound it keeps).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "cannula/geometry/obstacle_set.h"

namespace cannula::planner::detail {

/// Sum over obstacles of barrierPotential(d) at one point, and its gradient.
struct PointPotential {
  double value = 0.0;
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
};

/// Adds obstacle's exact barrierPotential(d(p)) to out, and its gradient in p
/// (from Obstacle::distance(), or central differences of step fd_step of
/// signedDistance() where the obstacle answers a zero gradient).
void addExactPotential(const geometry::Obstacle& obstacle, const Eigen::Vector3d& p, double eps,
                       double fd_step, PointPotential& out);

/// A bounding-volume hierarchy over the obstacles' bounds() whose nodes also
/// hold a far-field stand-in for their obstacles: obstacle j is seen from far
/// as d_j(p) ~ |p - c_j| - rho_j (c_j its box's centre, rho_j fitted from
/// probes at ten box diagonals: exact for a sphere), and a node of N
/// obstacles as N times barrierPotential(|p - C| - R) with C and R the means
/// of c_j and rho_j (so the first-order terms of the expansion vanish),
/// clamped to [dist(p, B), maxdist(p, B)] of the node's box B. A node is far
/// from p when its box's diagonal is at most `opening` times dist(p, B) (and
/// dist(p, B) > eps); far nodes are not opened, the rest are opened down to
/// leaves, whose obstacles are queried exactly. Immutable, thread safe;
/// holds a reference to the obstacles.
class FarField {
 public:
  FarField(const geometry::ObstacleSet& obstacles, double opening);

  /// The approximate sum of barrierPotential(d_j(p), eps) over obstacles
  /// (leaves' obstacles by signedDistance()).
  double potential(const Eigen::Vector3d& p, double eps) const;
  /// The same sum and its gradient in p (the exact gradient of the
  /// approximation, leaves' obstacles as in addExactPotential).
  PointPotential potentialAndGradient(const Eigen::Vector3d& p, double eps, double fd_step) const;

  std::size_t nodeCount() const { return nodes_.size(); }

 private:
  struct Node {
    Eigen::Vector3d lo, hi;  // box of the node's obstacles' boxes
    Eigen::Vector3d centre;  // C: mean of the obstacles' box centres
    double radius = 0.0;     // R: mean of their fitted radii
    double diagonal = 0.0;   // |hi - lo|
    double count = 0.0;      // N
    std::uint32_t first = 0, size = 0;  // obstacles order_[first, first + size)
    std::uint32_t left = 0, right = 0;  // children (0: a leaf; the root is 0)
  };
  std::uint32_t build(std::uint32_t first, std::uint32_t size,
                      const std::vector<Eigen::Vector3d>& centres,
                      const std::vector<double>& radii,
                      const std::vector<geometry::Aabb>& boxes);
  // Whether node n is far from p; if so, its stand-in distance s and ds/dp
  // (when ds is not null).
  bool farDistance(const Node& n, const Eigen::Vector3d& p, double eps, double& s,
                   Eigen::Vector3d* ds) const;

  const geometry::ObstacleSet& obstacles_;
  double opening_;
  std::vector<Node> nodes_;
  std::vector<std::uint32_t> order_;
};

}  // namespace cannula::planner::detail
