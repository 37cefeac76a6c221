/// @file
/// What a scene file says of one obstacle, checked by the scene loader and
/// turned into an Obstacle by geometry::loadObstacle. Plain data, no geometry.
#pragma once

#include <Eigen/Core>
#include <string>

namespace cannula::geometry {

struct ObstacleSpec {
  std::string type;  ///< "sphere", "mesh", "tetmesh", "octomap"
  std::string name;  ///< the scene's `name`, or "TYPE #INDEX"
  /// Where the spec came from, for messages: the scene file and "obstacles[i]".
  std::string scene_file;
  std::string key;

  // sphere (scene units)
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0.0;

  // file-backed obstacles
  std::string file;            ///< path resolved against the scene's folder
  std::string file_key_value;  ///< the path as written in the scene
  /// Scene units per file unit (file `units` over scene `units`).
  double file_scale = 1.0;
  /// Applied after unit conversion, scene units: p_scene = X * (scale * p_file).
  Eigen::Matrix4d transform = Eigen::Matrix4d::Identity();
  /// mesh: `"surface": true`, the triangles are an unsigned sheet, not a solid.
  bool surface = false;
};

}  // namespace cannula::geometry
