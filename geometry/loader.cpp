#include "cannula/geometry/loader.h"

#include "cannula/core/error.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/geometry/octree_obstacle.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/tetmesh_file.h"

namespace cannula::geometry {

std::shared_ptr<const Obstacle> loadObstacle(const ObstacleSpec& spec) {
  std::shared_ptr<Obstacle> obstacle;
  if (spec.type == "sphere") {
    obstacle = std::make_shared<Sphere>(spec.center, spec.radius);
  } else if (spec.type == "mesh") {
    obstacle = loadMeshObstacle(spec);
  } else if (spec.type == "tetmesh") {
    obstacle = loadTetMeshObstacle(spec);
  } else if (spec.type == "octomap") {
    obstacle = std::make_shared<OctreeObstacle>(spec);
  } else {
    throwInputError(spec.scene_file, spec.key + ".type",
                    "obstacle type '" + spec.type + "' is not supported yet");
  }
  obstacle->setName(spec.name);
  return obstacle;
}

ObstacleSet loadObstacles(const std::vector<ObstacleSpec>& specs) {
  std::vector<std::shared_ptr<const Obstacle>> obstacles;
  obstacles.reserve(specs.size());
  for (const ObstacleSpec& spec : specs) obstacles.push_back(loadObstacle(spec));
  return ObstacleSet(std::move(obstacles));
}

}  // namespace cannula::geometry
