#include "cannula/geometry/loader.h"

#include <new>
#include <stdexcept>

#include "cannula/core/error.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/geometry/octree_obstacle.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/tetmesh_file.h"

namespace cannula::geometry {

namespace {

std::shared_ptr<Obstacle> makeObstacle(const ObstacleSpec& spec) {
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
  return obstacle;
}

// Names the obstacle's file (and its scene key) in an error raised by the
// standard library or a third-party reader while loading it.
[[noreturn]] void throwLoadError(const ObstacleSpec& spec, const std::string& what) {
  if (spec.file.empty()) throwInputError(spec.scene_file, spec.key, what);
  if (spec.scene_file.empty()) throwInputError(spec.file, "", what);
  throwInputError(spec.scene_file, spec.key + ".file", spec.file + ": " + what);
}

}  // namespace

// Whatever goes wrong while loading is caused by the input: InputErrors pass
// as they are, anything else becomes one naming the file (exit 2, never an
// "internal error").
std::shared_ptr<const Obstacle> loadObstacle(const ObstacleSpec& spec) {
  std::shared_ptr<Obstacle> obstacle;
  try {
    obstacle = makeObstacle(spec);
  } catch (const InputError&) {
    throw;
  } catch (const std::bad_alloc&) {
    throwLoadError(spec, "not enough memory to load it");
  } catch (const std::length_error& e) {
    throwLoadError(spec, std::string("too large to load (") + e.what() + ")");
  } catch (const std::exception& e) {
    throwLoadError(spec, std::string("cannot be loaded: ") + e.what());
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
