/// @file
/// Scene files (CONTRACT section 3): reading and checking them.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "cannula/core/units.h"
#include "cannula/geometry/obstacle_spec.h"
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
  std::vector<kinematics::Tube> tubes;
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

/// The targets a batch plans for this scene: `targets`, else `target`.
std::vector<Eigen::Vector3d> batchTargets(const Scene& scene);

}  // namespace cannula::io
