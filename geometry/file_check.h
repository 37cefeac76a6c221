// Private to the geometry layer: checks shared by the file loaders.
#pragma once

#include <string>

namespace cannula::geometry::detail {

/// Throws cannula::InputError naming `path` when it is missing, a folder or
/// cannot be opened for reading (with the system's reason).
void checkReadable(const std::string& path);

}  // namespace cannula::geometry::detail
