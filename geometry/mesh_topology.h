// Private to the geometry layer: MeshObstacle's clean-up as named steps,
// each tested on its own (tests/geometry/test_mesh_topology.cpp). In order:
// weldVertices, dropRepeatedCorners, boundUsedVertices, analyseEdges,
// dropDanglingZeroArea, weldOpenEdges, decideSign, keepUsedVertices,
// capHoles; describeTopology words the outcome.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/obstacle.h"
#include "cannula/geometry/triangle_mesh.h"

namespace cannula::geometry::detail {

using Tri = std::array<int, 3>;

/// |cross| / longest^2: the triangle's width over its longest edge (0 for
/// coincident corners).
double relativeWidth(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c);

/// Vertices with identical coordinates welded (exact; -0 and +0 weld).
struct WeldedVertices {
  std::vector<Eigen::Vector3d> vertices;  ///< distinct, in order of first appearance
  std::vector<int> index;                 ///< input vertex -> welded vertex
};
/// Throws std::invalid_argument when a vertex is not finite.
WeldedVertices weldVertices(const std::vector<Eigen::Vector3d>& vertices);

/// The triangles on welded vertices, those with a corner repeated dropped.
struct KeptTriangles {
  std::vector<Tri> triangles;
  std::vector<std::uint8_t> zero_area;  ///< per kept triangle: collinear corners
  std::size_t repeated_dropped = 0;
};
/// Throws std::invalid_argument when an index is out of range (of
/// `mesh.vertices`), no triangle is left or every one has zero area.
KeptTriangles dropRepeatedCorners(const TriangleMesh& mesh, const WeldedVertices& welded);

/// Box of the vertices the triangles use and its diagonal. Throws
/// std::invalid_argument for coordinates beyond 1e60 or a diagonal under 1e-50.
struct UsedBox {
  Aabb box;
  double diagonal = 0.0;
};
UsedBox boundUsedVertices(const std::vector<Tri>& triangles,
                          const std::vector<Eigen::Vector3d>& vertices);

/// Triangles after orientation, their neighbours across edges of exactly two
/// uses (slot k: the edge from corner k to k+1, -1 for none) and the
/// defective undirected edges.
struct Topology {
  std::vector<Tri> tris;
  std::vector<std::array<int, 3>> neighbour;
  std::size_t open = 0, non_manifold = 0, misoriented = 0;
  std::size_t defects() const { return open + non_manifold + misoriented; }
};
/// orient: each component (joined across edges of exactly two uses) is
/// oriented consistently and then outward (the volume it bounds with its
/// boundary coned off from the boundary's centroid is positive); else the
/// orientation given is kept.
Topology analyseEdges(std::vector<Tri> tris, const std::vector<Eigen::Vector3d>& vertices,
                      bool orient);

/// Welds vertices of open edges closer than `tolerance` (grid cells of that
/// size from `lo`), drops triangles left with a repeated corner; returns the
/// number of vertices moved (0: `tris` untouched).
std::size_t snapOpenVertices(std::vector<Tri>& tris, const std::vector<Eigen::Vector3d>& vertices,
                             double tolerance, const Eigen::Vector3d& lo);

/// When `topo` has defects and some triangles have zero area: the
/// triangles without them, if that leaves fewer defective edges (then
/// `tris` and `topo` are replaced and the counts moved from kept to
/// dropped). Sets report->zero_area_kept or zero_area_dropped.
void dropDanglingZeroArea(std::vector<Tri>& tris, const std::vector<std::uint8_t>& zero_area,
                          const std::vector<Eigen::Vector3d>& vertices, bool orient, Topology& topo,
                          MeshTopology* report);

/// When `topo` has open edges: snapOpenVertices within `tolerance`, kept
/// (`topo` replaced, report->vertices_snapped set) if that leaves fewer
/// defective edges.
void weldOpenEdges(const std::vector<Tri>& tris, const std::vector<Eigen::Vector3d>& vertices,
                   bool orient, double tolerance, const Eigen::Vector3d& lo, Topology& topo,
                   MeshTopology* report);

/// Unsigned for a surface, else pseudonormals when closed, else the winding number.
MeshSign decideSign(bool surface, bool closed);

/// The vertices `triangles` use, renumbered in order of first use (the
/// triangles' indices rewritten).
std::vector<Eigen::Vector3d> keepUsedVertices(std::vector<Tri>& triangles,
                                              const std::vector<Eigen::Vector3d>& vertices);

/// The caps: the triangles' boundary as a 1-chain (net uses of each edge),
/// reversed, split into simple loops, each closed by a fan from its centroid
/// (one triangle for a loop of three). Appends centroid vertices to
/// `vertices`, sets *loops and returns the cap triangles.
std::vector<Tri> capHoles(const std::vector<Tri>& tris, std::vector<Eigen::Vector3d>& vertices,
                          std::size_t* loops);

/// MeshObstacle::describe()'s line.
std::string describeTopology(bool closed, MeshSign sign, const MeshTopology& t);

}  // namespace cannula::geometry::detail
