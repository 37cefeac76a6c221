/// @file
/// OctoMap occupancy grid obstacle (.bt and .ot files).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "cannula/geometry/obstacle.h"
#include "cannula/geometry/obstacle_spec.h"

namespace cannula::geometry {

/// The occupied cells of an OctoMap OcTree, loaded once from a file.
///
/// What counts as the obstacle: the union of the occupied leaf cubes, a leaf
/// being occupied when its log-odds are >= the tree's occupancy threshold
/// (octomap's default, probability 0.5; the same test FCL's octree applies).
/// Free and unknown space (cells the map never observed, and everything
/// outside the tree's cube) both count as free.
///
/// Signed distance (scene units): outside, the Euclidean distance to the
/// nearest occupied cube; inside an occupied cube, minus the distance to the
/// nearest free or unknown point (a real penetration depth, where FCL's
/// octree answers -1). Both come from a branch and bound over the octree's
/// cubes, exact up to rounding (tested against FCL's octree distance and
/// analytic box distances). This is the exact signed distance of the voxel
/// set, so it is 1-Lipschitz and continuous across the boundary.
/// It is not the distance to the surface the voxels approximate: for a map
/// whose cells are occupied when their centre is inside, the two differ by up
/// to half a cell diagonal, resolution * sqrt(3) / 2.
///
/// Frames and units: the file's coordinates p_M are in the spec's file units;
/// a scene point is p_W = X * (file_scale * p_M), X the spec's transform.
/// Rigid motions with a uniform scale (and reflections) are exact: queries are
/// mapped into the map frame and distances scaled back. Any other linear part
/// (non-uniform scale, shear) is rejected when loading.
///
/// Thread safety: immutable after construction; every query is const and safe
/// from several threads at once.
class OctreeObstacle final : public Obstacle {
 public:
  /// Loads spec.file (.bt or .ot, recognised by its first line) with
  /// spec.file_scale and spec.transform. Throws cannula::InputError naming
  /// the file (unreadable, not an OctoMap, another tree type than OcTree,
  /// corrupt or truncated data, no occupied cell) or spec.key + ".transform"
  /// (not a rigid motion with uniform scale).
  explicit OctreeObstacle(const ObstacleSpec& spec);
  ~OctreeObstacle() override;
  OctreeObstacle(const OctreeObstacle&) = delete;
  OctreeObstacle& operator=(const OctreeObstacle&) = delete;

  /// Signed distance of p_W (world, scene units), negative inside an occupied cell.
  double signedDistance(const Eigen::Vector3d& p_W) const override;
  /// Also the nearest point (outside: on the nearest occupied cube; inside:
  /// the nearest free or unknown point) and the gradient, unit length
  /// except where the point lies on the boundary (zero there).
  DistanceResult distance(const Eigen::Vector3d& p_W) const override;
  /// As asked. Outside the occupied cells, a finite upper_bound >= 0 prunes
  /// the search at that distance (an answer cut off is the bound itself,
  /// without nearest point or gradient); inside, the answer is exact.
  /// primitive_id is -1 (leaves have no stable index).
  DistanceResult distance(const Eigen::Vector3d& p_W,
                          const DistanceRequest& request) const override;
  /// A box containing every occupied cell (world, scene units).
  Aabb bounds() const override;
  ObstacleKind kind() const override { return ObstacleKind::kOctomap; }

  /// Leaf edge length of the finest cells, in scene units.
  double resolution() const;
  /// Occupied leaves in the tree (a pruned leaf stands for up to 8^k cells).
  std::size_t occupiedLeafCount() const;

  /// The occupied cells as boxes of the map's finest-cell lattice, where the
  /// map's frame is the scene's up to a translation and a uniform scale
  /// (the transform's linear part a positive multiple of the identity, as
  /// written, not up to rounding): lattice point L (integers) lies at
  /// origin_W + cell * L. Each box is the closed cube [lo, hi] of one
  /// occupied leaf (hi - lo = 2^k per axis for a leaf k levels above the
  /// finest). Empty (no value) for a rotated or reflected map. What
  /// DistanceField builds an exact field from (an octree holds nothing but
  /// these boxes).
  struct Lattice {
    Eigen::Vector3d origin_W = Eigen::Vector3d::Zero();
    double cell = 0.0;
    std::vector<std::array<std::int64_t, 6>> boxes;  ///< lo x, y, z, hi x, y, z
  };
  std::optional<Lattice> alignedLattice() const;
  /// Whether alignedLattice() has a value (without collecting the boxes).
  bool alignedWithScene() const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace cannula::geometry
