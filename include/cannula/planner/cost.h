/// @file
/// The obstacle cost c(q) = sum over obstacles of the integral of 1/d^2 along
/// the backbone (CONTRACT section 2), with a finite barrier near and inside
/// obstacles.
#pragma once

#include "cannula/geometry/obstacle_set.h"
#include "cannula/kinematics/kinematic_model.h"

namespace cannula::planner {

/// 1/d^2 for d >= eps; below eps its tangent line, 1/eps^2 + 2 (eps - d)/eps^3:
/// finite, continuous with a continuous slope, and still growing with
/// penetration, so a point on or inside an obstacle never yields inf or NaN.
double barrierPotential(double d, double eps);

/// Evaluates c(q). Immutable and thread safe; holds references to the model
/// and obstacles, which must outlive it.
class CostFunction {
 public:
  /// `spacing`: largest distance between sample points (scene units);
  /// `barrier_distance`: eps of barrierPotential (scene units).
  CostFunction(const kinematics::KinematicModel& model, const geometry::ObstacleSet& obstacles,
               double spacing, double barrier_distance);

  /// Sum over obstacles of the mean of barrierPotential(d) over the backbone
  /// points, each weighted by the share of arc length it stands for (the
  /// trapezoidal rule, so the cost does not jump as sample counts change).
  double cost(const kinematics::Backbone& backbone) const;
  double cost(const kinematics::Configuration& q) const { return cost(model_.backbone(q)); }

  const kinematics::KinematicModel& model() const { return model_; }
  const geometry::ObstacleSet& obstacles() const { return obstacles_; }
  double spacing() const { return spacing_; }

 private:
  const kinematics::KinematicModel& model_;
  const geometry::ObstacleSet& obstacles_;
  double spacing_;
  double barrier_distance_;
};

}  // namespace cannula::planner
