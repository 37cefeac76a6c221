/// @file
/// The one binary STL writer (read back by readMeshFile, mesh_file.h).
#pragma once

#include <string>
#include <vector>

#include "cannula/geometry/triangle_mesh.h"

namespace cannula::geometry {

/// Binary STL of the triangles of `parts`, in order, as one surface: an
/// 80-byte header (`header` cut or padded with spaces to 80 bytes), the
/// triangle count, and per triangle its unit normal ((b - a) x (c - a); zero
/// for a degenerate triangle) and vertices as little-endian floats (what
/// every STL tool writes) and a zero attribute word. Throws
/// std::invalid_argument when `header` starts with "solid" (readers would
/// take the file for ASCII STL) or the parts hold more than 2^32 - 1 triangles.
std::string binaryStl(const std::vector<const TriangleMesh*>& parts, const std::string& header);

/// binaryStl of one mesh.
std::string binaryStl(const TriangleMesh& mesh, const std::string& header);

}  // namespace cannula::geometry
