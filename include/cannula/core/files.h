/// @file
/// Reading and writing whole files, for every layer: only regular files are
/// read, and every write is atomic.
#pragma once

#include <string>

namespace cannula {

/// Writes `content` to `path` through a temporary file in the same folder and
/// a rename, so `path` is either untouched or complete. Throws InputError.
void writeFileAtomically(const std::string& path, const std::string& content);

/// Reads a whole file; throws InputError naming it when it cannot be read
/// (including a folder, FIFO, device or socket: only regular files are read).
std::string readFile(const std::string& path);

}  // namespace cannula
