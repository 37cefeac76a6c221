/// @file
/// Triangle-mesh files (through assimp, VTK files by our own reader) and the
/// `mesh` obstacle.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include "cannula/core/disk_cache.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/obstacle_spec.h"
#include "cannula/geometry/triangle_mesh.h"

namespace cannula::geometry {

/// Reads every triangle of a mesh file in the file's own coordinates, through
/// assimp (STL ASCII and binary, OBJ, PLY, OFF and whatever else assimp
/// reads). Normals, texture coordinates and colours are dropped before
/// identical vertices are joined (so STL facets weld), polygons are
/// triangulated, points and lines and degenerate triangles dropped, and node
/// transforms applied. VTK legacy `.vtk` and XML `.vtp` POLYDATA files
/// (any case of the extension) are read by cannula's own reader instead (ASCII
/// and BINARY legacy; XML ascii, base64 or appended, zlib or not): polygons
/// fan-triangulated, triangle strips split as VTK does, the file's winding
/// kept; an UNSTRUCTURED_GRID (`.vtk` or `.vtu`) is refused, pointing to the
/// `tetmesh` obstacle. Throws cannula::InputError naming `path` when the file
/// is missing, unreadable, malformed, without triangles or with a non-finite
/// vertex.
TriangleMesh readMeshFile(const std::string& path);

/// p <- X_SF * (scale * p) for every vertex: file units to scene units, then
/// the obstacle's `transform` (scene units).
void transformMesh(TriangleMesh& mesh, double scale, const Eigen::Matrix4d& X_SF);

/// The disk cache kind of preprocessed meshes (MeshObstacle::serialize()).
inline constexpr const char* kMeshCacheKind = "mesh";

/// The `mesh` obstacle of a scene (CONTRACT section 3): reads spec.file,
/// applies spec.file_scale then spec.transform, builds the MeshObstacle.
/// A mesh that is not closed is a surface with unsigned distance, and a
/// warning saying so goes to stderr once per load. With an enabled `cache`
/// the built obstacle is kept there under a hash of the file's bytes, scale,
/// transform and options, and read back instead of rebuilt (bit for bit the
/// same answers; an entry that does not check out is removed and rebuilt).
/// Throws cannula::InputError.
std::shared_ptr<MeshObstacle> loadMeshObstacle(const ObstacleSpec& spec,
                                               const DiskCache* cache = nullptr);

}  // namespace cannula::geometry
