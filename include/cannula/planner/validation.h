/// @file
/// Validity of a configuration per CONTRACT section 2, certified along the
/// whole backbone, not only at sample points.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>

#include "cannula/geometry/obstacle_set.h"
#include "cannula/kinematics/kinematic_model.h"
#include "cannula/planner/entry_space.h"

namespace cannula::planner {

struct ValidationOptions {
  double tolerance = 0.3;  ///< tip-to-target distance allowed (scene units)
  /// Clearance required beyond each tube's outer radius (the scene's `clearance`).
  double clearance = 0.0;
  /// Longest initial piece of the search along each arc (scene units);
  /// infinity: whole arcs (cut into pieces of at most one radian). The
  /// verdict does not depend on it, only the work does.
  double spacing = std::numeric_limits<double>::infinity();
  /// Accuracy of the reported min_clearance (scene units), or 0.1 % of its
  /// magnitude where that is larger.
  double accuracy = 1e-4;
  /// Stop as soon as validity is decided: the verdict is the same, but
  /// min_clearance is then only the smallest value met (>= the true minimum,
  /// not to `accuracy`; obstacles cleared by their bounding box alone add
  /// none) and, for an invalid plan, the first violation found.
  bool certify_only = false;
  /// A configuration the model reports elastically unstable
  /// (KinematicModel::stable) is invalid unless this is false
  /// (planner.allow_unstable).
  bool require_stable = true;
  /// A free entry (CONTRACT section 7): the model's base must lie in its
  /// region and its direction in its cone (EntrySpace::contains, with its
  /// tolerances) before anything else counts. Null: no such check.
  const EntrySpace* entry = nullptr;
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
  /// within `accuracy` of the true minimum; +inf without obstacles (or when
  /// every obstacle's box is too far to need a query); -inf when a number
  /// was not finite (see validate()).
  double min_clearance = 0.0;
  std::string closest_obstacle;
  std::string reason;  ///< why not valid; empty when valid
  /// KinematicModel::stable of q (nullopt for models that cannot snap).
  std::optional<bool> stable;
};

/// Checks q. The clearance search runs per arc and obstacle over pieces of
/// arc whose two ends have known signed distances da, db. The obstacle misses
/// the balls of those radii around the ends (distances are exact and
/// 1-Lipschitz), so every point of the piece's chord is at least as far from
/// the obstacle as from the boundary of the two balls' union (where they
/// overlap: the radius of the circle in which the spheres meet; else
/// (da + db - chord) / 2), and every point of the arc piece is within its
/// sagitta of the chord. A piece is certified when that bound minus the
/// sagitta exceeds the requirement, and split at its midpoint otherwise,
/// until it is certified, a violating point is found, or the reported minimum
/// is within `accuracy`. Before any of that, an obstacle whose bounding box
/// is provably farther from the arc than the requirement (and, when the
/// minimum is wanted, than the minimum found so far) is skipped. The
/// valid/invalid decision is exact up to floating point, for every obstacle
/// type.
///
/// Every number that is NaN or infinite fails the plan, never passes it: a
/// configuration, backbone, tip or target that is not finite, a required
/// clearance that is not, and any distance an obstacle answers that is not
/// a finite number (an obstacle is at a finite distance from every finite
/// point; an overflowing transform or a corrupt obstacle gives such
/// answers). The reason says which, e.g. "distance to obstacle 'x' is not a
/// finite number", and min_clearance is then -inf.
ValidationReport validate(const kinematics::KinematicModel& model,
                          const geometry::ObstacleSet& obstacles, const Eigen::VectorXd& q,
                          const Eigen::Vector3d& target, const ValidationOptions& options);

}  // namespace cannula::planner
