/// @file
/// What a plan looks like in the scene: the pieces exporters and the figure
/// renderer share (tube arcs, drawn diameters, scene box).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "cannula/geometry/obstacle.h"
#include "cannula/geometry/obstacle_set.h"
#include "cannula/io/scene.h"
#include "cannula/kinematics/kinematic_model.h"
#include "cannula/planner/plan_result.h"

namespace cannula::visual {

/// A plan placed in its scene. Holds references: the scene, model and
/// obstacles must outlive it. Immutable once built.
struct PlanView {
  const io::Scene& scene;
  const kinematics::KinematicModel& model;
  const geometry::ObstacleSet& obstacles;
  const planner::PlanResult& plan;
  /// The backbone of plan.q; empty (no arcs) when the plan holds no attempt.
  kinematics::Backbone backbone;
  /// The target shown: the plan's.
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  /// Box of the start, target, tip, backbone and obstacles (scene units).
  geometry::Aabb box;
  /// Per tube, the diameter it is drawn with (see drawnTubeDiameters).
  std::vector<double> diameters;
  /// Per tube, whether that diameter is the visible default (outer_diameter 0).
  std::vector<bool> default_diameter;
};

/// Places `plan` in its scene. `plan_file` names the plan in messages.
/// Throws cannula::InputError when the plan's tube count is not the scene's.
PlanView makePlanView(const io::Scene& scene, const kinematics::KinematicModel& model,
                      const geometry::ObstacleSet& obstacles, const planner::PlanResult& plan,
                      const std::string& plan_file);

}  // namespace cannula::visual
