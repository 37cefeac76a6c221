/// @file
/// Label volume obstacles (NIfTI, NRRD, MetaImage, read through ITK): the
/// union of the voxels carrying some labels, with its exact signed distance.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cannula/geometry/obstacle.h"
#include "cannula/geometry/obstacle_spec.h"
#include "cannula/geometry/octree_obstacle.h"

namespace cannula::geometry {

/// A label volume as its file describes it (no ITK type: the reader's
/// answer, decoded). Physical space LPS, in the file's units, as ITK reads
/// every format: the centre of voxel (i, j, k) (0-based) is
/// origin + direction * diag(spacing) * (i, j, k).
struct LabelVolume {
  std::array<int, 3> size{};  ///< voxels along the index axes
  Eigen::Vector3d spacing = Eigen::Vector3d::Ones();
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Matrix3d direction = Eigen::Matrix3d::Identity();  ///< columns: index axes in LPS
  /// One label per voxel, i fastest, then j, then k.
  std::vector<std::int32_t> labels;

  std::size_t voxelCount() const { return static_cast<std::size_t>(size[0]) * size[1] * size[2]; }
};

/// Reads spec.path() with ITK's image reader (NIfTI .nii/.nii.gz, NRRD
/// .nrrd/.seg.nrrd, MetaImage .mha/.mhd, recognised by their content as ITK
/// does) in an isolated child process, so a malformed file cannot crash the
/// process. Throws cannula::InputError naming the scene file and
/// spec.key + ".file": unreadable, not one of those formats, corrupt or
/// truncated, not 3-dimensional, more than one component per voxel, a label
/// that is not an integer in [-2^31, 2^31), a spacing or direction that is
/// not finite, positive and invertible, more than 2^30 voxels.
LabelVolume readLabelVolume(const ObstacleSpec& spec);

/// The voxels of a label volume whose label is selected, each the closed box
/// of its spacing around its centre (in continuous index, [i - 1/2, i + 1/2]
/// per axis), placed in the scene: p_W = X * (scale * F * p_LPS), F =
/// diag(-1, -1, 1) for `"space": "RAS"` (else the identity), scale and X the
/// spec's unit conversion and transform (any invertible affine map).
///
/// Signed distance (scene units): exact for that voxel set, 1-Lipschitz.
/// Outside, the distance to the nearest selected voxel box; inside, minus
/// the distance to the nearest point of no selected box (outside the volume
/// counts as unselected). Both are the distance to the union's boundary, the
/// faces between selected and unselected voxels: those faces (merged into
/// rectangles where coplanar and adjacent, which keeps their union) are
/// mapped to the scene and searched exactly by a bounding-volume tree of
/// their triangles. An affine map takes the boundary of a union to the
/// boundary of its image, so this is exact for oblique directions,
/// anisotropic spacing and any affine transform. The sign maps the query
/// back to continuous index and looks up the voxel it falls in (on a face
/// either side gives distance 0). Tested against brute force over the
/// voxel boxes.
///
/// Thread safety: immutable after construction; every query is const and
/// safe from several threads at once.
class LabelmapObstacle final : public Obstacle {
 public:
  /// The voxels of `volume` whose label is in spec.file()->labels (every
  /// non-zero label when empty), placed by spec's space, scale and
  /// transform. Throws cannula::InputError naming spec.key + ".labels" for a
  /// listed label that no voxel carries or an empty selection, and
  /// spec.key + ".transform" for a singular transform.
  LabelmapObstacle(const LabelVolume& volume, const ObstacleSpec& spec);
  ~LabelmapObstacle() override;
  LabelmapObstacle(const LabelmapObstacle&) = delete;
  LabelmapObstacle& operator=(const LabelmapObstacle&) = delete;

  double signedDistance(const Eigen::Vector3d& p_W) const override;
  /// Also the nearest boundary point and the gradient (unit, zero on the
  /// boundary); primitive_id indexes boundaryMesh()'s triangles.
  DistanceResult distance(const Eigen::Vector3d& p_W) const override;
  /// As asked; outside, a finite upper_bound > 0 prunes the search (an
  /// answer cut off is the bound itself, primitive_id -1).
  DistanceResult distance(const Eigen::Vector3d& p_W,
                          const DistanceRequest& request) const override;
  /// The selected voxels' box (world, scene units).
  Aabb bounds() const override;
  /// The boundary faces as triangles (world), outward.
  std::optional<TriangleMesh> boundaryMesh() const override;
  ObstacleKind kind() const override { return ObstacleKind::kLabelmap; }

  /// Whether p_W lies in a selected voxel: the sign of signedDistance (-
  /// inside), the voxel of p's continuous index rounded to the nearest
  /// centre (on a face either side, where the distance is 0). Authoritative
  /// where the boundary is not a manifold (voxels touching at an edge or a
  /// corner), unlike the boundary mesh's normals.
  bool contains(const Eigen::Vector3d& p_W) const;
  /// Selected voxels.
  std::size_t voxelCount() const;
  /// Whether voxel (i, j, k) of the volume is selected (false outside it).
  bool selected(const std::array<int, 3>& index) const;
  /// Continuous voxel index to scene: p_W = indexToWorld() * (i, j, k, 1).
  const Eigen::Matrix4d& indexToWorld() const;

  /// The selected voxels as boxes of a lattice aligned with the scene (runs
  /// of voxels along the first index axis, one box each), where the voxels
  /// are cubes along the scene's axes: indexToWorld()'s linear part a
  /// positive number times a signed permutation matrix, exactly as
  /// computed (so an isotropic volume whose direction is a signed
  /// permutation, in LPS or RAS, under a transform that only permutes,
  /// reflects, translates and scales uniformly). Empty otherwise. What
  /// DistanceField builds an exact field from by distance transforms, as
  /// for octomaps (see OctreeObstacle::Lattice).
  std::optional<OctreeObstacle::Lattice> alignedLattice() const;
  /// Whether alignedLattice() has a value (without collecting the boxes).
  bool alignedWithScene() const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace cannula::geometry
