#include "cannula/geometry/loader.h"

#include <algorithm>
#include <map>
#include <new>
#include <sstream>
#include <stdexcept>

#include "cannula/core/error.h"
#include "cannula/core/units.h"
#include "cannula/geometry/complement_obstacle.h"
#include "cannula/geometry/labelmap_obstacle.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/geometry/octree_obstacle.h"
#include "cannula/geometry/point_cloud.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/tetmesh_file.h"

namespace cannula::geometry {

namespace {

// Label volumes read so far by one loadObstacles call, by path: a scene
// listing many labels of one file reads it once.
using VolumeCache = std::map<std::string, std::shared_ptr<const LabelVolume>>;

std::shared_ptr<Obstacle> makeLabelmap(const ObstacleSpec& spec, VolumeCache* volumes) {
  if (volumes == nullptr) return std::make_shared<LabelmapObstacle>(readLabelVolume(spec), spec);
  std::shared_ptr<const LabelVolume>& volume = (*volumes)[spec.path()];
  if (volume == nullptr) volume = std::make_shared<const LabelVolume>(readLabelVolume(spec));
  return std::make_shared<LabelmapObstacle>(*volume, spec);
}

std::shared_ptr<Obstacle> makeObstacle(const ObstacleSpec& spec, const DiskCache* cache,
                                       VolumeCache* volumes) {
  if (const SphereSource* sphere = spec.sphereSource()) {
    if (spec.kind != ObstacleKind::kSphere)
      throwInputError(spec.scene_file, spec.key + ".type",
                      std::string("a ") + kindName(spec.kind) + " obstacle needs a file");
    return std::make_shared<Sphere>(sphere->center, sphere->radius);
  }
  switch (spec.kind) {
    case ObstacleKind::kMesh:
      return loadMeshObstacle(spec, cache);
    case ObstacleKind::kTetMesh:
      return loadTetMeshObstacle(spec);
    case ObstacleKind::kOctomap:
      return std::make_shared<OctreeObstacle>(spec);
    case ObstacleKind::kPoints:
      return loadPointCloudObstacle(spec);
    case ObstacleKind::kLabelmap:
      return makeLabelmap(spec, volumes);
    case ObstacleKind::kSphere:
    case ObstacleKind::kOther:
      break;
  }
  throwInputError(spec.scene_file, spec.key + ".type",
                  std::string("a ") + kindName(spec.kind) + " obstacle is not read from a file");
}

// Names the obstacle's file (and its scene key) in an error raised by the
// standard library or a third-party reader while loading it.
[[noreturn]] void throwLoadError(const ObstacleSpec& spec, const std::string& what) {
  if (spec.file() == nullptr) throwInputError(spec.scene_file, spec.key, what);
  if (spec.scene_file.empty()) throwInputError(spec.path(), "", what);
  throwInputError(spec.scene_file, spec.key + ".file", spec.path() + ": " + what);
}

// A file's obstacle, scaled and transformed, is held to the magnitudes of the
// scene's own numbers (kMaxSceneMagnitude): vertices of 1e100 or FLT_MAX, or
// an octomap of resolution 2147483647, are bad input like a coordinate of
// 1e100 in the scene, before any distance field or search computes with
// them. (Spheres are their checked center and radius.)
void checkReach(const ObstacleSpec& spec, const Obstacle& obstacle) {
  if (spec.file() == nullptr) return;
  const Aabb box = obstacle.bounds();
  const bool finite = box.min.allFinite() && box.max.allFinite();
  const double reach =
      finite ? std::max(box.min.cwiseAbs().maxCoeff(), box.max.cwiseAbs().maxCoeff()) : 0.0;
  if (finite && reach <= kMaxSceneMagnitude) return;
  std::ostringstream what;
  what.precision(3);
  what << "\"" << spec.path() << "\" (scaled and transformed) reaches ";
  if (finite)
    what << reach << " scene units from the origin";
  else
    what << "coordinates that are not finite numbers";
  what << "; every coordinate must be within 1e9 scene units";
  if (spec.scene_file.empty()) throwInputError(spec.path(), "", what.str());
  throwInputError(spec.scene_file, spec.key, what.str());
}

// A `free_inside` obstacle's inside must be well defined: a mesh must be
// closed (after capping its boundary loops when the scene says "cap"), else
// which side is the lumen would be a guess.
void checkLumen(const ObstacleSpec& spec, const Obstacle& obstacle) {
  const auto* mesh = dynamic_cast<const MeshObstacle*>(&obstacle);
  if (mesh == nullptr || mesh->sign() == MeshSign::kPseudonormal) return;
  const std::string what =
      spec.path() + " is " + mesh->describe() + "; \"free_inside\" needs a closed surface" +
      (spec.file()->cap ? " (capping its boundary loops did not close it)"
                        : ": \"cap\": true closes an open lumen's ends (cut vessels, the trachea)");
  if (spec.scene_file.empty()) throwInputError(spec.path(), "", what);
  throwInputError(spec.scene_file, spec.key + ".free_inside", what);
}

// Whatever goes wrong while loading is caused by the input: InputErrors pass
// as they are, anything else becomes one naming the file (exit 2, never an
// "internal error").
std::shared_ptr<const Obstacle> loadOne(const ObstacleSpec& spec, const DiskCache* cache,
                                        VolumeCache* volumes) {
  std::shared_ptr<Obstacle> obstacle;
  try {
    obstacle = makeObstacle(spec, cache, volumes);
  } catch (const InputError&) {
    throw;
  } catch (const std::bad_alloc&) {
    throwLoadError(spec, "not enough memory to load it");
  } catch (const std::length_error& e) {
    throwLoadError(spec, std::string("too large to load (") + e.what() + ")");
  } catch (const std::exception& e) {
    throwLoadError(spec, std::string("cannot be loaded: ") + e.what());
  }
  checkReach(spec, *obstacle);
  obstacle->setName(spec.name);
  if (const FileSource* file = spec.file(); file != nullptr && file->free_inside) {
    checkLumen(spec, *obstacle);
    auto lumen = std::make_shared<ComplementObstacle>(std::move(obstacle));
    lumen->setName(spec.name);
    return lumen;
  }
  return obstacle;
}

}  // namespace

std::shared_ptr<const Obstacle> loadObstacle(const ObstacleSpec& spec, const DiskCache* cache) {
  return loadOne(spec, cache, nullptr);
}

ObstacleSet loadObstacles(const std::vector<ObstacleSpec>& specs, const DiskCache* cache) {
  std::vector<std::shared_ptr<const Obstacle>> obstacles;
  obstacles.reserve(specs.size());
  VolumeCache volumes;
  // Each volume is dropped after the last obstacle reading it (a volume of
  // 256^3 labels holds 64 MB).
  std::map<std::string, std::size_t> uses;
  for (const ObstacleSpec& spec : specs)
    if (spec.kind == ObstacleKind::kLabelmap && spec.file() != nullptr) ++uses[spec.path()];
  for (const ObstacleSpec& spec : specs) {
    obstacles.push_back(loadOne(spec, cache, &volumes));
    if (spec.kind == ObstacleKind::kLabelmap && spec.file() != nullptr && --uses[spec.path()] == 0)
      volumes.erase(spec.path());
  }
  return ObstacleSet(std::move(obstacles));
}

}  // namespace cannula::geometry
