// Private to the geometry layer: checks shared by the file loaders.
#pragma once

#include <string>

#include "cannula/geometry/obstacle_spec.h"

namespace cannula::geometry::detail {

/// Throws cannula::InputError naming `path` when it is missing, a folder or
/// cannot be opened for reading (with the system's reason).
void checkReadable(const std::string& path);

/// Same for spec.file, naming the scene file and key first where the spec
/// came from a scene ("scene.json: obstacles[2].file: /x/y.stl: no such file").
void checkSpecFile(const ObstacleSpec& spec);

}  // namespace cannula::geometry::detail
