// Private to the geometry layer: handing a file to a third-party importer
// (assimp) without trusting it with the process.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

namespace cannula::geometry::detail {

/// Checks every count in the header of an STL, PLY or OFF file (the formats
/// picked by extension, as assimp picks its importer) against the file's size
/// in bytes, before assimp allocates anything for them: a binary STL must be
/// exactly 84 + 50 n bytes, each PLY element needs its minimal bytes (binary
/// sizes, or two characters per ASCII value), each OFF vertex and face at
/// least a short line. Other formats are left to the isolated import.
/// Throws cannula::InputError naming `path`.
void checkMeshHeader(const std::string& path, std::uint64_t size);

/// What the isolated child may take.
struct IsolationLimits {
  double timeout_s = 60.0;  ///< wall time before it is killed
  /// Address space it may add to what the process has (RLIMIT_AS; not under
  /// sanitizers), capped at the machine's memory; 0: the machine's memory.
  std::uint64_t memory_bytes = 0;
};

/// Runs `work` in a forked child process and returns the bytes it returned,
/// so that an importer that aborts (assimp's ai_assert), crashes, hangs or
/// runs out of memory on a malformed file costs a clean error instead of the
/// process (or the machine's memory). An InputError thrown by `work` is
/// rethrown unchanged; any other exception, the child's death by a signal or
/// exit, or its running past the time limit (it is then killed) throws
/// cannula::InputError reading "FILE: WHAT: the importer crashed (...)" with
/// the last line the child printed. Whatever the child prints goes to that
/// capture, never to the command line's output.
///
/// fork() copies only the calling thread: call this where no other thread of
/// the process holds a lock the child needs (malloc's are safe under glibc).
/// The loaders call it from loadObstacles, which runs before any planning or
/// field-building thread starts and after those of an earlier scene joined.
/// When fork() itself fails, `work` runs in this process instead.
std::string runIsolated(const std::string& file, const std::string& what,
                        const std::function<std::string()>& work,
                        const IsolationLimits& limits = {});

}  // namespace cannula::geometry::detail
