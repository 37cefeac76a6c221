/// @file
/// Scene files (CONTRACT section 3): reading and checking them.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cannula/core/units.h"
#include "cannula/geometry/obstacle_spec.h"
#include "cannula/kinematics/cosserat_model.h"
#include "cannula/kinematics/kinematic_model.h"
#include "cannula/kinematics/tube_set.h"
#include "cannula/planner/options.h"

namespace cannula::io {

/// Largest magnitude of any coordinate or length a scene may hold (see
/// cannula::kMaxSceneMagnitude). Obstacle files are held to it too once
/// scaled and transformed (geometry::loadObstacle checks).
using cannula::kMaxSceneMagnitude;
/// Smallest positive length (a radius, tolerance, step, spacing or cell):
/// reciprocals and counts of smaller ones overflow.
inline constexpr double kMinSceneLength = 1e-9;

/// A checked scene. Every length is in the scene's units.
struct Scene {
  std::string file;  ///< the path it was read from (as given)
  std::string name;
  std::string units = "mm";
  double unit_in_cm = 0.1;
  /// robot.model: "circular" (CONTRACT sections 1-2) or a mechanics-based
  /// model ("bending"; CONTRACT section 6).
  std::string model = "circular";
  /// The planner's view of each tube: for the circular model the scene's
  /// tubes, for a physical model what PhysicalTubeSet::view() makes of them.
  std::vector<kinematics::Tube> tubes;
  /// A physical model's tubes as the scene gives them (empty for circular).
  std::vector<kinematics::PhysicalTube> physical_tubes;
  /// robot.integration_tolerance and robot.max_step ("cosserat" only).
  kinematics::CosseratOptions cosserat;
  kinematics::BasePose base;
  double clearance = 0.0;
  std::vector<geometry::ObstacleSpec> obstacles;
  std::optional<Eigen::Vector3d> target;
  std::vector<Eigen::Vector3d> targets;
  /// The scene's `planner` block over the paper's defaults in the scene's units.
  planner::PlannerOptions planner;
};

/// Reads and checks the scene at `path`. Throws cannula::InputError with one
/// line naming the file and the key (or JSON line and column) on bad input.
/// Unknown keys are reported on stderr once each and otherwise ignored.
Scene loadScene(const std::string& path);

/// Same, from text; `path` is used for messages and to resolve obstacle files.
Scene parseScene(const std::string& text, const std::string& path);

/// The keys a scene's `planner` block may hold (every other one is reported
/// and ignored), in the order the parser reads them.
std::vector<std::string> plannerKeys();

/// The scene's kinematic model: CircularArcModel, BendingModel or CosseratModel.
std::unique_ptr<kinematics::KinematicModel> robotModel(const Scene& scene);

/// The targets a batch plans for this scene: `targets`, else `target`.
std::vector<Eigen::Vector3d> batchTargets(const Scene& scene);

}  // namespace cannula::io
