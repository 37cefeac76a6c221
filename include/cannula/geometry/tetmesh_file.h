/// @file
/// Tetrahedral-mesh files and the `tetmesh` obstacle. assimp reads none of
/// these formats, so they are parsed here.
#pragma once

#include <Eigen/Core>
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/obstacle_spec.h"
#include "cannula/geometry/triangle_mesh.h"

namespace cannula::geometry {

/// Nodes and tetrahedra (4 corner indices into `nodes`, either orientation).
struct TetMesh {
  std::vector<Eigen::Vector3d> nodes;
  std::vector<std::array<int, 4>> tets;
};

/// Reads a tetrahedral mesh, chosen by extension: Gmsh `.msh` (ASCII
/// formats 2.x and 4.1; element types 4 and 11, corners only), TetGen
/// `.node`/`.ele` (either name; the other is found beside it), VTK legacy
/// `.vtk` unstructured grids (ASCII or BINARY, formats up to 5.1) and VTK XML
/// `.vtu` unstructured grids (ascii, base64 or appended data, zlib or not;
/// cell types 10 and 24, corners only). Other elements are ignored. Throws cannula::InputError
/// naming the file and line on bad input, including a mesh without
/// tetrahedra, a node index out of range, a tetrahedron of zero volume and a
/// non-finite coordinate.
TetMesh readTetMeshFile(const std::string& path);

/// The boundary: faces of exactly one tetrahedron, counter-clockwise seen
/// from outside the volume. Throws std::invalid_argument when a face is
/// shared by more than two tetrahedra or a tetrahedron has zero volume.
TriangleMesh tetMeshBoundary(const TetMesh& mesh);

/// The `tetmesh` obstacle of a scene: reads spec.file, applies
/// spec.file_scale then spec.transform, and builds a MeshObstacle of type
/// "tetmesh" from the boundary, negative inside the volume. Throws
/// cannula::InputError.
std::shared_ptr<MeshObstacle> loadTetMeshObstacle(const ObstacleSpec& spec);

}  // namespace cannula::geometry
