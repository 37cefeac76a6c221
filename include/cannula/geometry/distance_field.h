/// @file
/// Signed distance fields on a regular grid: a fast stand-in for a
/// file-backed obstacle in the optimizer's cost. Never used to decide
/// validity, which always asks the exact obstacle.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "cannula/core/disk_cache.h"
#include "cannula/geometry/obstacle.h"
#include "cannula/geometry/obstacle_set.h"
#include "cannula/geometry/obstacle_spec.h"

namespace cannula::geometry {

/// How a field's grid is laid out. Lengths in scene units.
struct DistanceFieldOptions {
  /// Grid spacing. Coarsened (and the info says so) when the grid would
  /// exceed max_nodes.
  double cell = 1.0;
  /// The grid covers the obstacle's bounds grown by this much on every side.
  double margin = 10.0;
  /// Most grid nodes (4 bytes each once built, about 10 while building).
  std::size_t max_nodes = std::size_t{1} << 25;
  /// "sampled" builds: most exact queries of the source beyond the block
  /// corners and centres (at most 2 per 512 nodes), so the build time is
  /// bounded whatever the obstacle (an octree query costs microseconds; a
  /// large, dense voxel map would otherwise ask one for every node near its
  /// surface). See DistanceField for how it is shared.
  std::size_t max_samples = std::size_t{1} << 20;
  /// Threads a build uses (withDistanceFields: shared among the obstacles
  /// it builds at once); 0: the machine's, at most 8. The field does not
  /// depend on it (nor does the cache key).
  unsigned threads = 0;
};

/// How a distance field was made: from the triangles of a mesh or of a
/// label map's boundary (exact at the nodes near the surface), from an
/// octomap's or label map's voxels by distance transforms (exact at the
/// nodes; maps aligned with the scene's axes), by sampling the obstacle's
/// distance (other octomaps), or read from the field cache.
enum class FieldMethod { kTriangles, kVoxels, kSampled, kCache };

/// "triangles", "voxels", "sampled" or "cache" (the bench report's names).
inline const char* fieldMethodName(FieldMethod method) {
  return method == FieldMethod::kTriangles ? "triangles"
         : method == FieldMethod::kVoxels  ? "voxels"
         : method == FieldMethod::kSampled ? "sampled"
                                           : "cache";
}

/// What was built or loaded, for messages and benchmarks.
struct DistanceFieldInfo {
  std::string obstacle;                          ///< the obstacle's name
  std::array<int, 3> nodes{};                    ///< grid nodes along x, y, z
  double cell = 0.0;                             ///< grid spacing used (scene units)
  double seconds = 0.0;                          ///< build or load time
  std::size_t bytes = 0;                         ///< memory of the values
  bool from_cache = false;                       ///< read from the cache instead of built
  std::string cache_file;                        ///< where it was read or written; empty: no cache
  FieldMethod method = FieldMethod::kTriangles;  ///< how it was made (see FieldMethod)
  std::size_t samples = 0;  ///< "sampled": exact queries of the obstacle made (else 0)
};

/// A signed distance sampled on a regular grid and interpolated trilinearly.
///
/// Inside the grid the value is the trilinear interpolant of the node values
/// and the gradient is the interpolant's own gradient (so the two agree to
/// finite differences); outside, d(c) + |p - c| with c the nearest grid point,
/// an upper bound of the exact distance's growth, with the matching gradient.
/// Node values are exact where they matter most and close elsewhere:
/// - "triangles" (meshes and tetrahedral meshes' boundaries; label volumes
///   that "voxels" does not take, e.g. oblique or anisotropic ones, from the
///   faces between selected and unselected voxels): every node within 1.5
///   cells of the surface (a label map's: sqrt(3) cells, every corner of a
///   cell the surface crosses) gets its exact distance to the nearest
///   triangle, signed by the obstacle's own rule: a mesh's is that
///   triangle's pseudonormal (MeshObstacle's), a label map's the voxel the
///   node falls in (LabelmapObstacle::contains; its boundary is not a
///   manifold where voxels touch at an edge or a corner, so its normals
///   would not do); farther nodes take the nearest of their 26 neighbours' triangles,
///   propagated outward breadth first (closest-point propagation, as in
///   Batty's level-set builder; in a fixed number of z slabs, one thread
///   each), each then improved by walking to nearer triangles across edges
///   (and around a corner nearest to it), then corrected in passes from
///   every neighbour's triangle until none is nearer. They hold the exact
///   distance to some triangle: an upper bound, exact unless the search
///   stops in a local minimum (far inside, near a medial axis); their sign
///   is carried from the surface band, which is exact because two adjacent
///   nodes farther apart in distance than one cell cannot lie on opposite
///   sides of the surface. The values do not depend on the number of
///   threads.
/// - "voxels" (OctoMap grids whose transform's linear part is a positive
///   multiple of the identity, and label volumes of cubic voxels along the
///   scene's axes, LabelmapObstacle::alignedLattice): the grid is made of points of the map's
///   voxel lattice (refined m times, or every j-th kept, so that the cell is
///   at most the one asked for) and every node holds the exact signed
///   distance of the voxel set, from two Euclidean distance transforms of
///   the lattice (Felzenszwalb and Huttenlocher): the nearest point of a
///   voxel cube to a lattice point is a lattice point. The grid is not
///   coarsened: a lattice beyond max_nodes is "sampled" instead (a label
///   volume's, "triangles").
/// - "sampled" (any other obstacle, e.g. rotated OctoMap grids): the exact
///   signedDistance at the corners of blocks of 8^3 cells; a block (or half,
///   quarter, ... of one) is interpolated from its corners when no surface
///   can cross it and no node in it is within sqrt(3) cells of the surface
///   (every corner farther from the surface than half its diagonal plus
///   sqrt(3) cells) and its centre, sampled too, is predicted to 0.05 cells;
///   else it is halved, with exact samples at the new corners, down to
///   single cells. So every node within sqrt(3) cells of the surface is
///   exact. The samples near a surface go with its area in cells, so the
///   build is bounded: beyond the corners and block centres at most
///   DistanceFieldOptions::max_samples queries are made. When the blocks
///   that need refining would need more (400 each expected), the cell grows
///   until they fit (a coarser grid refined fully beats a fine one cut
///   short); and each such block gets an equal share of what is left, spent
///   level by level, nearest the surface first, a box its share cannot split
///   being interpolated. The result does not depend on the number of
///   threads; every thread reads only what earlier phases wrote.
///
/// Thread safety: immutable after construction; queries are const and safe
/// from many threads.
class DistanceField final : public Obstacle {
 public:
  /// Builds the field of `source` (see the class comment for how). Throws
  /// std::invalid_argument for a non-positive cell or margin, or bounds of
  /// `source` that are not finite or reach beyond 1e30 (float values could
  /// not hold the distances). The grid is laid out in double precision, so
  /// no extent, cell or node count overflows: at most max_nodes nodes and
  /// 2^20 along any axis, the cell no wider than the grid's longest side.
  static std::shared_ptr<const DistanceField> build(const Obstacle& source,
                                                    const DistanceFieldOptions& options,
                                                    DistanceFieldInfo* info = nullptr);

  /// Writes the field to `path` atomically (binary, this machine's byte
  /// order) with `key`, the fingerprint of what it was built from. Throws
  /// cannula::InputError when the file cannot be written.
  void save(const std::string& path, std::uint64_t key) const;
  /// Reads a field written by save() with the same key; nullptr when the file
  /// is missing, another version, corrupt or has another key (a stale cache
  /// entry is rebuilt, never trusted). bounds(), kind() and name come from `source`.
  static std::shared_ptr<const DistanceField> load(const std::string& path, std::uint64_t key,
                                                   const Obstacle& source);
  /// What save() writes, as bytes (a disk cache entry).
  std::string encode(std::uint64_t key) const;
  /// What load() reads, from bytes: nullptr unless they are encode(key)'s.
  static std::shared_ptr<const DistanceField> decode(const std::string& bytes, std::uint64_t key,
                                                     const Obstacle& source);

  double signedDistance(const Eigen::Vector3d& p_W) const override;
  /// The value and its gradient (of the interpolant, not unit length in
  /// general); no nearest point.
  DistanceResult distance(const Eigen::Vector3d& p_W) const override;
  /// The value, and its gradient when asked; an interpolation costs the same
  /// whatever the bound, which is ignored. No nearest point, primitive_id -1.
  DistanceResult distance(const Eigen::Vector3d& p_W,
                          const DistanceRequest& request) const override;
  /// The source's bounds.
  Aabb bounds() const override { return bounds_; }
  /// The source's type.
  ObstacleKind kind() const override { return kind_; }

  const std::array<int, 3>& nodes() const { return n_; }
  double cell() const { return cell_; }
  const Eigen::Vector3d& origin() const { return origin_; }
  /// Value at node (i, j, k).
  float node(int i, int j, int k) const {
    return values_[(static_cast<std::size_t>(k) * n_[1] + j) * n_[0] + i];
  }

 private:
  DistanceField() = default;
  double interpolate(const Eigen::Vector3d& p, Eigen::Vector3d* gradient) const;

  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  double cell_ = 1.0;
  std::array<int, 3> n_{};
  std::vector<float> values_;
  Aabb bounds_;
  ObstacleKind kind_ = ObstacleKind::kOther;
};

/// Fingerprint of an obstacle for the field cache: a 64-bit hash of its
/// geometry as built (a mesh's welded triangles; otherwise its file's bytes,
/// scale and transform), the field options and the format version.
std::uint64_t distanceFieldKey(const Obstacle& obstacle, const ObstacleSpec& spec,
                               const DistanceFieldOptions& options);

/// The disk cache kind of distance fields: entries CACHE/<key>.sdf.
inline constexpr const char* kFieldCacheKind = "sdf";

/// The optimizer's obstacles: `exact` with every mesh, tetmesh and octomap
/// obstacle replaced by its DistanceField (spheres are kept: they are exact
/// and cheap). `specs` are the scene's, in the same order. With an enabled
/// `cache` each field is read from its entry <distanceFieldKey>.sdf when
/// present and valid, else built and written there (an entry that does not
/// check out is removed and rebuilt; the write may evict the least recently
/// used entries, see DiskCache). `info` receives one entry per field.
/// `progress`, when given, is told as each field starts (`done` of the
/// `total` fields finished so far, `obstacle` the name of the one starting)
/// and once more as each finishes (`obstacle` empty); it is called from the
/// building threads, one call at a time.
/// Throws cannula::InputError when the cache folder cannot be written.
using FieldProgress =
    std::function<void(std::size_t done, std::size_t total, const std::string& obstacle)>;
ObstacleSet withDistanceFields(const ObstacleSet& exact, const std::vector<ObstacleSpec>& specs,
                               const DistanceFieldOptions& options, const DiskCache& cache,
                               std::vector<DistanceFieldInfo>* info = nullptr,
                               const FieldProgress& progress = {});
/// As above with DiskCache(cache_dir) (its default size bound); "" for none.
ObstacleSet withDistanceFields(const ObstacleSet& exact, const std::vector<ObstacleSpec>& specs,
                               const DistanceFieldOptions& options, const std::string& cache_dir,
                               std::vector<DistanceFieldInfo>* info = nullptr);

}  // namespace cannula::geometry
