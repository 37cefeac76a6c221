/// @file
/// What a scene file says of one obstacle, checked by the scene loader and
/// turned into an Obstacle by geometry::loadObstacle. Plain data, no geometry.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace cannula::geometry {

/// What an obstacle is: the scene's obstacle types, and kOther for
/// obstacles built in code (test shapes, wrappers).
enum class ObstacleKind { kSphere, kMesh, kTetMesh, kOctomap, kPoints, kLabelmap, kOther };

/// The scene's type name: "sphere", "mesh", "tetmesh", "octomap", "points",
/// "labelmap" ("other" for kOther).
const char* kindName(ObstacleKind kind);

/// The kind a scene's `type` names, or nothing for an unknown name (kOther
/// has no scene name).
std::optional<ObstacleKind> parseObstacleKind(const std::string& name);

/// Whether obstacles of this kind are read from a file (mesh, tetmesh,
/// octomap, points, labelmap).
bool isFileKind(ObstacleKind kind);

/// A sphere obstacle, in scene units.
struct SphereSource {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

/// A file-backed obstacle (mesh, tetmesh, octomap, points, labelmap).
struct FileSource {
  std::string path;             ///< resolved against the scene's folder
  std::string path_as_written;  ///< the `file` value as the scene has it
  /// Scene units per file unit (file `units` over scene `units`).
  double scale = 1.0;
  /// Applied after unit conversion, scene units: p_scene = X * (scale * p_file).
  Eigen::Matrix4d transform = Eigen::Matrix4d::Identity();
  /// mesh: `"surface": true`, the triangles are an unsigned sheet, not a solid.
  bool surface = false;
  /// points: the balls' radius (scene units, > 0), around the points as
  /// placed in the scene (after scale and transform).
  double radius = 0.0;
  /// `"free_inside": true`: the free space is inside the surface (a lumen);
  /// the obstacle is the complement of the solid the file describes, its
  /// signed distance negated (ComplementObstacle).
  bool free_inside = false;
  /// mesh with free_inside: `"cap": true` closes the boundary loops of an
  /// open surface (cut vessel ends) with triangle fans, which then count as
  /// walls. Without it an open surface with free_inside is refused.
  bool cap = false;
  /// labelmap: the labels whose voxels form the obstacle (empty: every
  /// non-zero label), and `"space": "RAS"` (the scene's x and y are the
  /// negated LPS x and y of the file's physical space).
  std::vector<std::int32_t> labels;
  bool ras = false;
};

struct ObstacleSpec {
  ObstacleKind kind = ObstacleKind::kSphere;
  std::string name;  ///< the scene's `name`, or "TYPE #INDEX"
  /// Where the spec came from, for messages: the scene file and "obstacles[i]".
  std::string scene_file;
  std::string key;
  /// A sphere's shape or a file's location: which one follows from `kind`.
  std::variant<SphereSource, FileSource> source;

  /// A file-backed spec of `kind` reading `path` (as written: `path` too).
  static ObstacleSpec fromFile(ObstacleKind kind, const std::string& path);
  /// A sphere spec.
  static ObstacleSpec sphere(const Eigen::Vector3d& center, double radius);

  /// The file part, or nullptr for a sphere.
  const FileSource* file() const { return std::get_if<FileSource>(&source); }
  FileSource* file() { return std::get_if<FileSource>(&source); }
  /// The sphere part, or nullptr for a file-backed spec.
  const SphereSource* sphereSource() const { return std::get_if<SphereSource>(&source); }
  /// The file's path, or "" for a sphere (for messages).
  const std::string& path() const;
};

}  // namespace cannula::geometry
