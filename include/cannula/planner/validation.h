/// @file
/// Validity of a configuration per CONTRACT section 2, certified along the
/// whole backbone, not only at sample points.
#pragma once

#include <Eigen/Core>
#include <string>

#include "cannula/geometry/obstacle_set.h"
#include "cannula/kinematics/kinematic_model.h"

namespace cannula::planner {

struct ValidationOptions {
  double tolerance = 0.3;  ///< tip-to-target distance allowed (scene units)
  /// Clearance required beyond each tube's outer radius (the scene's `clearance`).
  double clearance = 0.0;
  /// Initial piece length for the search along each arc (scene units).
  double spacing = 0.5;
  /// Accuracy of the reported min_clearance (scene units), or 0.1 % of its
  /// magnitude where that is larger.
  double accuracy = 1e-4;
};

struct ValidationReport {
  bool valid = false;
  bool tip_ok = false;
  bool lengths_ok = false;
  /// Every backbone point is certified to keep a signed distance above its
  /// tube's outer radius + clearance.
  bool clearance_ok = false;
  double tip_error = 0.0;
  Eigen::Vector3d tip = Eigen::Vector3d::Zero();
  /// Smallest (signed distance - required clearance) found along the backbone,
  /// within `accuracy` of the true minimum; +inf without obstacles.
  double min_clearance = 0.0;
  std::string closest_obstacle;
  std::string reason;  ///< why not valid; empty when valid
};

/// Checks q. The clearance search runs per arc and obstacle: a piece of arc
/// length L whose midpoint has signed distance d keeps every point above
/// d - L/2 (signed distances are 1-Lipschitz and arc length bounds chord
/// length), so a piece is certified when d - L/2 exceeds the requirement and
/// split otherwise, until it is certified, a violating point is found, or the
/// reported minimum is within `accuracy`. The valid/invalid decision is exact
/// up to floating point, for every obstacle type.
ValidationReport validate(const kinematics::KinematicModel& model,
                          const geometry::ObstacleSet& obstacles, const Eigen::VectorXd& q,
                          const Eigen::Vector3d& target, const ValidationOptions& options);

}  // namespace cannula::planner
