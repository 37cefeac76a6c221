// Private to the geometry layer: DistanceField's "triangles" build (see the
// class comment) as named steps, each tested on its own
// (tests/geometry/test_triangle_field.cpp): seedBand, markExact,
// propagate, fillUnreached, assignSigns. One build for every obstacle with
// triangles: what it asks of the obstacle beyond them (its distance where
// no triangle reached a node, its sign near the surface) is a
// TriangleFieldSource, a mesh's (MeshFieldSource) or a label map's
// (LabelmapFieldSource).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "cannula/geometry/labelmap_obstacle.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/triangle_mesh.h"
#include "field_grid.h"

namespace cannula::geometry::detail {

/// What the build asks of the obstacle whose triangles it propagates.
class TriangleFieldSource {
 public:
  virtual ~TriangleFieldSource() = default;
  /// The obstacle's exact signed distance at p (>= 0 when unsigned).
  virtual double signedDistance(const Eigen::Vector3d& p) const = 0;
  /// The distance from p to triangle f of the triangles the build is given,
  /// with the obstacle's sign at p (exact where f is p's nearest triangle).
  virtual double signedDistanceToTriangle(const Eigen::Vector3d& p, std::size_t f) const = 0;
  /// False: the field is left unsigned (a surface).
  virtual bool isSigned() const = 0;
  /// Whether a sign costs a tree walk (the seeds are then shared among the
  /// threads).
  virtual bool costlySign() const = 0;
};

/// A mesh's own rule: its pseudonormal, or the winding number of its
/// triangles and caps, or unsigned; for the triangles of its boundaryMesh().
class MeshFieldSource final : public TriangleFieldSource {
 public:
  explicit MeshFieldSource(const MeshObstacle& mesh) : mesh_(mesh) {}
  double signedDistance(const Eigen::Vector3d& p) const override { return mesh_.signedDistance(p); }
  double signedDistanceToTriangle(const Eigen::Vector3d& p, std::size_t f) const override {
    return mesh_.signedDistanceToTriangle(p, f);
  }
  bool isSigned() const override { return mesh_.sign() != MeshSign::kUnsigned; }
  bool costlySign() const override { return mesh_.sign() == MeshSign::kWindingNumber; }

 private:
  const MeshObstacle& mesh_;
};

/// A label map: the sign of the voxel p falls in (LabelmapObstacle::
/// contains), not of the triangles, whose surface is not a manifold where
/// voxels touch at an edge or a corner; for the triangles `tm` of its
/// boundaryMesh().
class LabelmapFieldSource final : public TriangleFieldSource {
 public:
  LabelmapFieldSource(const LabelmapObstacle& labels, const TriangleMesh& tm)
      : labels_(labels), tm_(tm) {}
  double signedDistance(const Eigen::Vector3d& p) const override {
    return labels_.signedDistance(p);
  }
  double signedDistanceToTriangle(const Eigen::Vector3d& p, std::size_t f) const override;
  bool isSigned() const override { return true; }
  bool costlySign() const override { return false; }

 private:
  const LabelmapObstacle& labels_;
  const TriangleMesh& tm_;
};

/// Per node: a distance (unsigned until assignSigns) and the triangle it is
/// the distance to (-1: none yet, or asked of the mesh itself).
struct TriangleField {
  std::vector<float> dist;
  std::vector<std::int32_t> nearest;
};

/// Node idx's grid coordinates (i, j, k).
inline std::array<int, 3> nodeCoordinates(const Grid& g, std::size_t idx) {
  const auto nx = static_cast<std::size_t>(g.n[0]), ny = static_cast<std::size_t>(g.n[1]);
  return {static_cast<int>(idx % nx), static_cast<int>((idx / nx) % ny),
          static_cast<int>(idx / (nx * ny))};
}

/// Calls visit(m) for each of node idx's (up to six) axis neighbours.
template <typename Visit>
void forEachNeighbour(const Grid& g, std::size_t idx, Visit&& visit) {
  const auto nx = static_cast<std::size_t>(g.n[0]);
  const std::size_t nxy = nx * static_cast<std::size_t>(g.n[1]);
  const auto [i, j, k] = nodeCoordinates(g, idx);
  if (i > 0) visit(idx - 1);
  if (i + 1 < g.n[0]) visit(idx + 1);
  if (j > 0) visit(idx - nx);
  if (j + 1 < g.n[1]) visit(idx + nx);
  if (k > 0) visit(idx - nxy);
  if (k + 1 < g.n[2]) visit(idx + nxy);
}

/// Calls visit(m) for each of the (up to 26) nodes around node idx: across
/// its faces, edges and corners.
template <typename Visit>
void forEachNeighbour26(const Grid& g, std::size_t idx, Visit&& visit) {
  const auto nx = static_cast<std::ptrdiff_t>(g.n[0]);
  const std::ptrdiff_t nxy = nx * g.n[1];
  const auto ii = static_cast<std::ptrdiff_t>(idx);
  const auto [i, j, k] = nodeCoordinates(g, idx);
  for (int dk = -1; dk <= 1; ++dk) {
    if (k + dk < 0 || k + dk >= g.n[2]) continue;
    for (int dj = -1; dj <= 1; ++dj) {
      if (j + dj < 0 || j + dj >= g.n[1]) continue;
      for (int di = -1; di <= 1; ++di) {
        if (i + di < 0 || i + di >= g.n[0] || (di == 0 && dj == 0 && dk == 0)) continue;
        visit(static_cast<std::size_t>(ii + di + dj * nx + dk * nxy));
      }
    }
  }
}

/// 1. Each triangle's distance at the nodes in its box grown by `band`,
/// the smallest kept (as float; nearest: that triangle); infinity and -1
/// elsewhere. So every node within `band` of the triangles holds its exact
/// distance. `workers` threads take slabs of z; the result does not depend
/// on their number.
TriangleField seedBand(const TriangleMesh& tm, const Grid& g, double band, unsigned workers);

/// The nodes whose distance is at most `band` (exact after seedBand).
std::vector<std::uint8_t> markExact(const std::vector<float>& dist, double band);

/// 2. The rest, in layers of breadth-first steps from the exact nodes: each
/// node of a layer tries the triangles of its neighbours in earlier layers,
/// then walks from the nearest of them to nearer triangles across its edges
/// (and around its corner when the nearest point is one), until none is
/// nearer; then passes correct the nodes from every neighbour's triangle
/// (the nodes the last pass improved and their neighbours), until none
/// improves. Exact nodes are not changed; every other value is the distance
/// to its nearest[] triangle (an upper bound on the true distance), or
/// infinity when never reached. `workers` threads share each layer and
/// pass; the result does not depend on their number.
void propagate(const TriangleMesh& tm, const Grid& g, const std::vector<std::uint8_t>& exact,
               TriangleField& field, unsigned workers = 1);

/// A node left without a finite value asks the source (|signedDistance|),
/// nearest -1.
void fillUnreached(const TriangleFieldSource& source, const Grid& g, TriangleField& field);

/// 3. Signs (for a signed source): exact at the exact nodes and those with
/// nearest -1 (the source's signed distance, from their nearest triangle),
/// then carried breadth first to every other node from a neighbour.
void assignSigns(const TriangleFieldSource& source, const Grid& g,
                 const std::vector<std::uint8_t>& exact, TriangleField& field,
                 unsigned workers = workerCount());

/// All of it for triangles `tm` of `source`, exact within `band` of them:
/// the field's values, x fastest, on `workers` threads (the values do not
/// depend on their number).
std::vector<float> buildFromTriangles(const TriangleMesh& tm, const TriangleFieldSource& source,
                                      const Grid& g, double band, unsigned workers);

/// A mesh's field (its boundaryMesh()), exact within 1.5 cells.
std::vector<float> buildFromTriangles(const MeshObstacle& mesh, const Grid& g,
                                      unsigned workers = workerCount());

/// A label map's field (its boundary faces, signed by its voxels), exact
/// within sqrt(3) cells: at every corner of a cell the surface crosses.
std::vector<float> buildFromTriangles(const LabelmapObstacle& labels, const Grid& g,
                                      unsigned workers = workerCount());

}  // namespace cannula::geometry::detail
