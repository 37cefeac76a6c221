/// @file
/// Builds obstacles from checked scene specs.
#pragma once

#include <memory>
#include <vector>

#include "cannula/core/disk_cache.h"
#include "cannula/geometry/obstacle.h"
#include "cannula/geometry/obstacle_set.h"
#include "cannula/geometry/obstacle_spec.h"

namespace cannula::geometry {

/// Builds one obstacle. Throws cannula::InputError naming the scene file and
/// key (or the obstacle's own file and line) for a file that cannot be used,
/// including one whose obstacle, scaled and transformed, reaches past
/// kMaxSceneMagnitude from the origin.
/// With an enabled `cache`, meshes are read from it when their file's
/// content was preprocessed before (see loadMeshObstacle).
std::shared_ptr<const Obstacle> loadObstacle(const ObstacleSpec& spec,
                                             const DiskCache* cache = nullptr);

/// Builds every obstacle, in order. Labelmap obstacles naming the same file
/// (by its resolved path) share one read of it.
ObstacleSet loadObstacles(const std::vector<ObstacleSpec>& specs, const DiskCache* cache = nullptr);

}  // namespace cannula::geometry
