// Voxelised balls built with the OctoMap API, shared by the octree tests and
// benchmark. Reference distances are exact for the voxel set (analytic
// distances to its axis-aligned cubes), independent of the code under test.
#pragma once

#include <octomap/OcTree.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "cannula/geometry/obstacle_spec.h"

namespace cannula::test {

/// An `octomap` obstacle's spec for `file` ("map", obstacles[0] of scene.json).
inline geometry::ObstacleSpec octomapSpec(const std::string& file, double file_scale = 1.0,
                                          const Eigen::Matrix4d& X = Eigen::Matrix4d::Identity()) {
  geometry::ObstacleSpec spec;
  spec.kind = geometry::ObstacleKind::kOctomap;
  spec.source = geometry::FileSource{};
  spec.name = "map";
  spec.scene_file = "scene.json";
  spec.key = "obstacles[0]";
  spec.file()->path = file;
  spec.file()->path_as_written = file;
  spec.file()->scale = file_scale;
  spec.file()->transform = X;
  return spec;
}

struct Ball {
  Eigen::Vector3d center;
  double radius;
};

/// Which voxels a ball claims.
enum class Voxelise {
  kCenterInside,  ///< voxel centre within the ball: |sd_voxels - sd_ball| <= res sqrt(3)/2
  kTouching,      ///< voxel cube meets the ball: voxels contain the ball (conservative)
};

/// A voxel cube of edge `size` about `center` (map frame).
struct Voxel {
  Eigen::Vector3d center;
  double size;
  octomap::OcTreeKey key;
};

inline double boxDistance(const Eigen::Vector3d& p, const Voxel& v) {
  return ((p - v.center).cwiseAbs() - Eigen::Vector3d::Constant(v.size / 2)).cwiseMax(0.0).norm();
}

/// Voxels of resolution `res` (finest OctoMap level) claimed by the balls,
/// and, when `free_margin` > 0, the unclaimed voxels within that many voxels
/// of a ball's bounding box.
struct VoxelGrid {
  std::vector<Voxel> occupied;
  std::vector<Voxel> free;
};

inline VoxelGrid voxelise(const octomap::OcTree& tree, const std::vector<Ball>& balls,
                          Voxelise rule, int free_margin = 0) {
  const double res = tree.getResolution();
  VoxelGrid grid;
  octomap::OcTreeKey lo, hi;
  Eigen::Vector3d a = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), b = -a;
  for (const Ball& ball : balls) {
    a = a.cwiseMin(ball.center - Eigen::Vector3d::Constant(ball.radius + (free_margin + 1) * res));
    b = b.cwiseMax(ball.center + Eigen::Vector3d::Constant(ball.radius + (free_margin + 1) * res));
  }
  tree.coordToKeyChecked(a.x(), a.y(), a.z(), lo);
  tree.coordToKeyChecked(b.x(), b.y(), b.z(), hi);
  for (unsigned x = lo[0]; x <= hi[0]; ++x)
    for (unsigned y = lo[1]; y <= hi[1]; ++y)
      for (unsigned z = lo[2]; z <= hi[2]; ++z) {
        const Voxel v{
            {tree.keyToCoord(static_cast<octomap::key_type>(x)),
             tree.keyToCoord(static_cast<octomap::key_type>(y)),
             tree.keyToCoord(static_cast<octomap::key_type>(z))},
            res,
            octomap::OcTreeKey(static_cast<octomap::key_type>(x), static_cast<octomap::key_type>(y),
                               static_cast<octomap::key_type>(z))};
        bool claimed = false, near = false;
        for (const Ball& ball : balls) {
          const double d = rule == Voxelise::kCenterInside ? (v.center - ball.center).norm()
                                                           : boxDistance(ball.center, v);
          claimed = claimed || d <= ball.radius;
          const Eigen::Vector3d off = (v.center - ball.center).cwiseAbs();
          near = near || off.maxCoeff() <= ball.radius + free_margin * res;
        }
        if (claimed)
          grid.occupied.push_back(v);
        else if (free_margin > 0 && near)
          grid.free.push_back(v);
      }
  return grid;
}

/// Marks `occupied` occupied and `free` free in `tree` (everything else stays
/// unknown), then prunes, as a map-building tool would.
inline void fill(octomap::OcTree& tree, const std::vector<Voxel>& occupied,
                 const std::vector<Voxel>& free = {}) {
  for (const Voxel& v : occupied) tree.updateNode(v.key, true, true);
  for (const Voxel& v : free) tree.updateNode(v.key, false, true);
  tree.updateInnerOccupancy();
  tree.toMaxLikelihood();
  tree.prune();
}

/// Exact signed distance of the union of `occupied`, given that every voxel
/// not in it is free and that the free ones nearest to any occupied one are
/// in `free` (true for a free margin of at least one voxel).
inline double voxelSignedDistance(const VoxelGrid& grid, const Eigen::Vector3d& p_M) {
  double outside = std::numeric_limits<double>::infinity();
  for (const Voxel& v : grid.occupied) outside = std::min(outside, boxDistance(p_M, v));
  if (outside > 0.0) return outside;
  double inside = std::numeric_limits<double>::infinity();
  for (const Voxel& v : grid.free) inside = std::min(inside, boxDistance(p_M, v));
  return -inside;
}

}  // namespace cannula::test
