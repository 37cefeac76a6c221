/// @file
/// Triangle-mesh obstacle: signed point distance through FCL, sign from
/// angle-weighted pseudonormals.
#pragma once

#include <memory>
#include <string>

#include "cannula/geometry/obstacle.h"
#include "cannula/geometry/triangle_mesh.h"

namespace cannula::geometry {

/// How a MeshObstacle treats the triangles it is given.
struct MeshObstacleOptions {
  /// What type() answers: "mesh" or "tetmesh".
  std::string type = "mesh";
  /// true: each closed component is oriented consistently and then so that
  /// its enclosed volume is positive (normals outward); every closed
  /// component is taken as a solid, so nested shells are not cavities.
  /// false: the orientation given is trusted (a tetrahedral mesh's boundary,
  /// outward from the volume, cavities included); a mesh whose neighbouring
  /// triangles disagree is then not closed.
  bool orient_outward = true;
};

/// An obstacle bounded by triangles given in world coordinates (scene units).
///
/// Built once: vertices with identical coordinates are welded, triangles with
/// a repeated vertex or zero area are dropped, one FCL BVH (OBBRSS) is built,
/// and per-face, per-edge and per-vertex angle-weighted pseudonormals are
/// stored. The mesh is *closed* when every edge borders exactly two triangles
/// that traverse it in opposite directions (a consistently oriented,
/// edge-manifold surface without boundary).
///
/// Distance: the Euclidean distance to the nearest point of the triangles,
/// found by fcl::distance against a zero-radius sphere at the query point.
/// For a closed mesh it is signed, negative inside: the sign is that of
/// (p - c) . N, with c the nearest point and N the pseudonormal of the feature
/// (face, edge or vertex) c lies on (Baerentzen and Aanaes 2005), which is
/// exact for a closed, non-self-intersecting surface. An open mesh is a
/// surface and its distance is unsigned (>= 0 everywhere). Either way the
/// distance is 1-Lipschitz.
///
/// Thread safety: immutable after construction; every query is const and may
/// be called from many threads at once (FCL requests and results are local
/// to each call).
class MeshObstacle final : public Obstacle {
 public:
  /// Throws std::invalid_argument when a vertex is not finite, an index is
  /// out of range, or no triangle of non-zero area is left.
  explicit MeshObstacle(const TriangleMesh& mesh_W, MeshObstacleOptions options = {});
  ~MeshObstacle() override;
  MeshObstacle(const MeshObstacle&) = delete;
  MeshObstacle& operator=(const MeshObstacle&) = delete;

  /// Signed distance (closed) or distance (open) of p_W, scene units.
  double signedDistance(const Eigen::Vector3d& p_W) const override;
  /// Also the nearest point on the triangles (world frame) and the gradient
  /// of the (signed) distance, (p - c)/|p - c| times the sign; on the surface
  /// itself the gradient is the feature's unit pseudonormal (closed) or
  /// the face normal (open).
  DistanceResult distance(const Eigen::Vector3d& p_W) const override;
  /// Distance from p_W to one triangle (an index into boundaryMesh()'s
  /// triangles), signed as signedDistance() is, by the pseudonormal of the
  /// triangle's feature nearest to p_W: equal to signedDistance(p_W) when the
  /// triangle is a nearest one. Throws std::out_of_range for a bad index.
  double signedDistanceToTriangle(const Eigen::Vector3d& p_W, std::size_t triangle) const;
  /// Box of the welded vertices.
  Aabb bounds() const override;
  /// The welded triangles, oriented as used (outward for a closed mesh).
  std::optional<TriangleMesh> boundaryMesh() const override;
  std::string type() const override;

  /// Whether the distance is signed (see the class comment).
  bool closed() const;
  /// Triangles after clean-up.
  std::size_t triangleCount() const;
  /// Vertices after welding.
  std::size_t vertexCount() const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace cannula::geometry
