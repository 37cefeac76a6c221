#include "cannula/geometry/obstacle_spec.h"

namespace cannula::geometry {

const char* kindName(ObstacleKind kind) {
  switch (kind) {
    case ObstacleKind::kSphere:
      return "sphere";
    case ObstacleKind::kMesh:
      return "mesh";
    case ObstacleKind::kTetMesh:
      return "tetmesh";
    case ObstacleKind::kOctomap:
      return "octomap";
    case ObstacleKind::kPoints:
      return "points";
    case ObstacleKind::kLabelmap:
      return "labelmap";
    case ObstacleKind::kOther:
      break;
  }
  return "other";
}

std::optional<ObstacleKind> parseObstacleKind(const std::string& name) {
  for (ObstacleKind k : {ObstacleKind::kSphere, ObstacleKind::kMesh, ObstacleKind::kTetMesh,
                         ObstacleKind::kOctomap, ObstacleKind::kPoints, ObstacleKind::kLabelmap})
    if (name == kindName(k)) return k;
  return std::nullopt;
}

bool isFileKind(ObstacleKind kind) {
  return kind == ObstacleKind::kMesh || kind == ObstacleKind::kTetMesh ||
         kind == ObstacleKind::kOctomap || kind == ObstacleKind::kPoints ||
         kind == ObstacleKind::kLabelmap;
}

ObstacleSpec ObstacleSpec::fromFile(ObstacleKind kind, const std::string& path) {
  ObstacleSpec spec;
  spec.kind = kind;
  FileSource file;
  file.path = path;
  file.path_as_written = path;
  spec.source = file;
  return spec;
}

ObstacleSpec ObstacleSpec::sphere(const Eigen::Vector3d& center, double radius) {
  ObstacleSpec spec;
  spec.kind = ObstacleKind::kSphere;
  spec.source = SphereSource{center, radius};
  return spec;
}

const std::string& ObstacleSpec::path() const {
  static const std::string none;
  const FileSource* f = file();
  return f ? f->path : none;
}

}  // namespace cannula::geometry
