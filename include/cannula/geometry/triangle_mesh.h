/// @file
/// An indexed triangle mesh (world frame, scene units): what mesh and
/// tetrahedral-mesh obstacles are built from, and what exporters draw.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

namespace cannula::geometry {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  /// Vertex indices, counter-clockwise seen from outside for a closed mesh.
  std::vector<std::array<int, 3>> triangles;
};

}  // namespace cannula::geometry
