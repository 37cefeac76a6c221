/// @file
/// Triangle-mesh obstacle: exact point distance to the triangles, signed by
/// angle-weighted pseudonormals (closed meshes) or by the generalised winding
/// number (meshes that are not closed).
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "cannula/geometry/obstacle.h"
#include "cannula/geometry/triangle_mesh.h"

namespace cannula::geometry {

/// How a MeshObstacle treats the triangles it is given.
struct MeshObstacleOptions {
  /// What kind() answers: kMesh or kTetMesh.
  ObstacleKind kind = ObstacleKind::kMesh;
  /// true: each component (triangles joined across edges of exactly two
  /// triangles) is oriented consistently and then outward, by the sign of the
  /// volume it encloses with its holes coned off from their centroid; so
  /// nested shells are all solid, not cavities.
  /// false: the orientation given is trusted (a tetrahedral mesh's boundary,
  /// outward from the volume, cavities included); neighbouring triangles
  /// that disagree make the mesh not closed (misoriented edges).
  bool orient_outward = true;
  /// true: the triangles are a sheet, not a solid: the distance is unsigned
  /// (>= 0 everywhere), closed or not, and no hole is capped.
  bool surface = false;
  /// true: an open surface's boundary loops are closed by triangle fans from
  /// their centroids (detail::capHoles) that become part of the surface, so
  /// the distance counts them as walls and the mesh is closed when they
  /// close it (a lumen cut at its ends: `"cap": true`). A closed mesh is
  /// unchanged. MeshTopology::holes and cap_triangles count them.
  bool cap_holes = false;
};

/// How a MeshObstacle decides inside from outside.
enum class MeshSign {
  kPseudonormal,   ///< closed: the nearest feature's pseudonormal
  kWindingNumber,  ///< not closed: the winding number of the triangles and caps
  kUnsigned,       ///< MeshObstacleOptions::surface: no inside
};

/// What the clean-up found and did (counts of undirected edges, triangles).
struct MeshTopology {
  std::size_t open_edges = 0;          ///< used by one triangle
  std::size_t non_manifold_edges = 0;  ///< used by three or more
  std::size_t misoriented_edges = 0;   ///< two triangles traversing it the same way
  std::size_t holes = 0;               ///< boundary loops capped (winding number only)
  std::size_t cap_triangles = 0;
  std::size_t repeated_vertex_dropped = 0;  ///< triangles with a corner repeated after welding
  std::size_t zero_area_kept = 0;           ///< collinear corners, kept (they close the surface)
  std::size_t zero_area_dropped = 0;  ///< collinear corners, dropped (the mesh closes without)
  std::size_t vertices_snapped = 0;   ///< open-edge vertices welded within 1e-9 of the box diagonal
};

/// An obstacle bounded by triangles given in world coordinates (scene units).
///
/// **Clean-up** (built once). Vertices with identical coordinates are welded
/// (exact, so the verdict is the same whatever the file's units). A triangle
/// with a repeated vertex after welding is dropped; every other triangle is
/// kept, zero-area ones included: its points lie on its edges, so it changes
/// no distance, and it may be what closes the surface. Only when the mesh is
/// closed without its zero-area triangles (they dangle) are they dropped.
/// When edges are still open, vertices of open edges closer than 1e-9 of the
/// box diagonal are welded too, if that leaves fewer defective edges (no
/// vertex of a closed part is ever moved). Coordinates beyond 1e60 scene
/// units or a box diagonal under 1e-50 are refused: every product of the
/// distance computation (squared norms, products of dot products) stays
/// finite and normal for points within about 1e60 of the mesh.
///
/// **Closed** means every edge borders exactly two triangles that traverse it
/// in opposite directions (a consistently oriented, edge-manifold surface
/// without boundary); `topology()` counts the edges that are not.
///
/// **Distance**: the exact Euclidean distance to the nearest point of the
/// triangles and caps (an AABB tree, branch and bound), negative inside:
///  - closed (MeshSign::kPseudonormal): the sign of (p - c) . N, with c the
///    nearest point and N the angle-weighted pseudonormal of the feature
///    (face, edge or vertex) c lies on (Baerentzen and Aanaes 2005), exact
///    for a closed, non-self-intersecting surface. Where that feature touches
///    a sliver (width under 1e-8 of its longest edge, whose normal rounding
///    decides) the sign is the winding number's instead, which is exact there
///    too.
///  - not closed (MeshSign::kWindingNumber): the surface S is the triangles
///    plus *caps*: the boundary of the triangles as a 1-chain (each edge's
///    uses counted +1 one way, -1 the other; open, non-manifold and
///    misoriented edges are where this is not zero) is split into loops and
///    each loop is closed by a fan from its centroid (one triangle for a
///    loop of three), oriented against it. S is then a closed cycle: its
///    generalised winding number w(p) (Jacobson et al. 2013; solid angles
///    over 4 pi) is an integer off S, constant on each connected component of
///    the complement of S, and changes only across S. The solid is w > 0.5
///    and the signed distance is d(p) = +-dist(p, S). Soundness: if w(p) <=
///    0.5 the open ball of radius d(p) about p misses S, so w is constant on
///    it and the whole ball is outside the solid; and d is 1-Lipschitz (on
///    one side of S it is a distance; between points of opposite signs the
///    segment crosses S, where d = 0). So validation's certificate (the
///    obstacle misses the ball of radius d about a point of positive d)
///    holds for the solid the planner is told about, which is the mesh with
///    its holes closed by the caps: points seen through a hole are at their
///    distance to the cap, never farther. w is evaluated hierarchically
///    (Barill et al. 2018: the tree's nodes farther than 2 radii count by a
///    second-order dipole expansion, the rest triangle by triangle, about
///    O(log n) per query) and recomputed exactly, triangle by triangle, when
///    it is not within 0.25 of an integer at a point off the surface.
///  - surface (MeshSign::kUnsigned): the distance to the triangles, >= 0.
///
/// A query point that is not finite gets a NaN distance (callers treat it as
/// failure); one so far away that squared distances overflow gets its
/// distance to the bounding box, a lower bound, with nearest point on it.
///
/// Thread safety: immutable after construction; every query is const and may
/// be called from many threads at once.
class MeshObstacle final : public Obstacle {
 public:
  /// Throws std::invalid_argument when a vertex is not finite, coordinates
  /// are too large or the mesh too small (see above), an index is out of
  /// range, no triangle with three distinct vertices is left, or every
  /// triangle has zero area.
  explicit MeshObstacle(const TriangleMesh& mesh_W, MeshObstacleOptions options = {});
  ~MeshObstacle() override;
  MeshObstacle(const MeshObstacle&) = delete;
  MeshObstacle& operator=(const MeshObstacle&) = delete;

  /// Signed distance (unsigned for a surface) of p_W, scene units.
  double signedDistance(const Eigen::Vector3d& p_W) const override;
  /// Also the nearest point on the triangles and caps (world frame) and the
  /// gradient of the (signed) distance, (p - c)/|p - c| times the sign; on
  /// the surface itself the gradient is the feature's unit pseudonormal
  /// (closed) or the face normal.
  DistanceResult distance(const Eigen::Vector3d& p_W) const override;
  /// As asked; primitive_id is the nearest triangle (an index into
  /// boundaryMesh()'s triangles, caps included; -1 when cut off by the
  /// bound or for a point too far for squared distances). A finite
  /// upper_bound >= 0 prunes the tree search at that distance; a point
  /// farther than it from every triangle is then answered without its
  /// nearest triangle when it is outside the box, or the winding number says
  /// it is outside (for a closed mesh this assumes, as its sign does, that
  /// the surface bounds a solid: shells outward, cavities inward, no self
  /// intersection), and by the full search otherwise. Upper bounds < 0 are
  /// ignored (exact answers).
  DistanceResult distance(const Eigen::Vector3d& p_W,
                          const DistanceRequest& request) const override;
  /// Distance from p_W to one triangle (an index into boundaryMesh()'s
  /// triangles, caps included), signed as signedDistance() is: equal to
  /// signedDistance(p_W) when the triangle is a nearest one. Throws
  /// std::out_of_range for a bad index.
  double signedDistanceToTriangle(const Eigen::Vector3d& p_W, std::size_t triangle) const;
  /// Generalised winding number of p_W about the triangles and caps, as the
  /// sign is decided by (hierarchical, exact when near a half-integer).
  double windingNumber(const Eigen::Vector3d& p_W) const;
  /// Box of the welded vertices.
  Aabb bounds() const override;
  /// The welded triangles, oriented as used (outward where the mesh was
  /// oriented), then the caps (winding-number meshes).
  std::optional<TriangleMesh> boundaryMesh() const override;
  ObstacleKind kind() const override;

  /// Whether the cleaned-up mesh is closed (see the class comment).
  bool closed() const;
  /// How the sign is decided.
  MeshSign sign() const;
  /// What the clean-up found.
  const MeshTopology& topology() const;
  /// One line for a loader's message: what was found and how the sign is
  /// decided, e.g. "not closed (12 open edges, 0 non-manifold, 0
  /// misoriented); inside decided by the generalised winding number, 1 hole
  /// capped".
  std::string describe() const;
  /// Triangles after clean-up, caps not counted.
  std::size_t triangleCount() const;
  /// Vertices after welding, cap centroids not counted.
  std::size_t vertexCount() const;

  /// Everything the constructor computed (clean-up, signs, search tree) as
  /// bytes for the disk cache: this machine's byte order, a format tag and
  /// a checksum.
  std::string serialize() const;
  /// The obstacle serialize() wrote, answering every query bit for bit as
  /// the original; nullptr when `bytes` are not that (another format
  /// version, truncated, corrupt, or not well formed: a bad cache entry is
  /// rebuilt, never trusted). Its name is not kept.
  static std::shared_ptr<MeshObstacle> deserialize(const std::string& bytes);
  /// The same from `size` bytes at `data`.
  static std::shared_ptr<MeshObstacle> deserialize(const char* data, std::size_t size);

 private:
  struct Impl;
  explicit MeshObstacle(std::unique_ptr<const Impl> impl);
  std::unique_ptr<const Impl> impl_;
};

}  // namespace cannula::geometry
