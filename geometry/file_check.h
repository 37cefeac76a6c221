// Private to the geometry layer: checks shared by the file loaders.
#pragma once

#include <cstdint>
#include <string>

#include "cannula/geometry/obstacle_spec.h"

namespace cannula::geometry::detail {

/// Why `path` cannot be read as an obstacle file, or "" when it can: "no such
/// file", "is a folder, not a file", "is a FIFO (named pipe), not a regular
/// file", "cannot be read: Permission denied". Only regular files are read:
/// the path is stat()ed before anything opens it, since opening a FIFO blocks
/// until a writer comes and a device such as /dev/zero never ends. `size`
/// receives the file's size in bytes when the answer is "".
std::string unreadableReason(const std::string& path, std::uint64_t& size);

/// Throws cannula::InputError naming `path` when unreadableReason gives a
/// reason; returns the file's size in bytes otherwise.
std::uint64_t checkReadable(const std::string& path);

/// The file part of a file-backed spec; throws cannula::InputError naming the
/// scene and key when the spec has none (a sphere's spec).
const FileSource& fileOf(const ObstacleSpec& spec);

/// Same for spec.path(), naming the scene file and key first where the spec
/// came from a scene ("scene.json: obstacles[2].file: /x/y.stl: no such file").
std::uint64_t checkSpecFile(const ObstacleSpec& spec);

/// The file name's extension after its last dot, lower-cased ("" when the
/// name has no dot): "mesh.STL" -> "stl", "a.b/c" -> "".
std::string lowerExtension(const std::string& path);

/// The whole content of a regular file. The descriptor it reads is checked
/// again with fstat(), so a path swapped for a FIFO after checkReadable is
/// refused too. Throws cannula::InputError naming `path`.
std::string readRegularFile(const std::string& path);

/// Throws cannula::InputError naming `file` and `where` unless `count` items
/// of at least `min_bytes_each` bytes fit in `available` (+ `slack`) bytes,
/// without overflow: "the header says 99999999 vertices (at least 6 bytes
/// each) but the file has only 120 bytes for them". Called on every count
/// read from a header before anything is allocated for it. `slack` allows
/// for a last line without its newline.
void checkCountFits(const std::string& file, const std::string& where, std::uint64_t count,
                    std::uint64_t min_bytes_each, std::uint64_t available, const std::string& items,
                    std::uint64_t slack = 0);

}  // namespace cannula::geometry::detail
