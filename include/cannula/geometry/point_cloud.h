/// @file
/// Point clouds (PLY, XYZ text) as obstacles: the union of balls of one
/// radius around the points (CONTRACT section 8, `"type": "points"`).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "cannula/geometry/obstacle.h"
#include "cannula/geometry/obstacle_spec.h"

namespace cannula::geometry {

/// The points of a point cloud file, in the file's coordinates:
/// - `.ply`: the `vertex` element's x, y, z (any PLY scalar type), in
///   ascii, binary_little_endian or binary_big_endian; other elements
///   (faces, edges) and properties (normals, colours) are read past;
/// - `.xyz`, `.txt`, `.csv`: one point a line, its first three numbers
///   (separated by spaces, tabs, commas or semicolons; more columns, such
///   as normals or colours, are ignored); `#` starts a comment.
/// Throws cannula::InputError naming the file (and the line or element)
/// for anything else: a count the file cannot hold, a coordinate that is
/// not a finite number, a file without points.
std::vector<Eigen::Vector3d> readPointCloudFile(const std::string& path);

/// The union of the closed balls of radius r around points c_i (world frame,
/// scene units).
///
/// Signed distance: min_i |p - c_i| - r, from the nearest point (a k-d
/// tree, nanoflann). Outside the union and on its boundary that is the
/// exact distance. Inside it is negative but may be shallower than the
/// exact depth (the distance to the nearest point outside every ball, which
/// can exceed r - |p - c_i| where balls overlap): -max_i (r - |p - c_i|), the
/// depth of p in its deepest single ball, a lower bound on the true depth.
/// Inside is invalid for the planner whatever its depth; negated
/// (`free_inside`), the value stays a lower bound on the true clearance, so
/// the verdicts stay conservative. It is 1-Lipschitz (a minimum of
/// 1-Lipschitz functions).
///
/// Thread safety: immutable after construction; queries are const and safe
/// from many threads.
class PointCloudObstacle final : public Obstacle {
 public:
  /// Throws std::invalid_argument for no points, a point that is not finite,
  /// or a radius that is not a positive finite number.
  PointCloudObstacle(std::vector<Eigen::Vector3d> points, double radius);
  ~PointCloudObstacle() override;

  double signedDistance(const Eigen::Vector3d& p_W) const override;
  /// With the nearest boundary point of the nearest ball and the unit
  /// gradient (zero at a point's centre); primitive_id is the point's index.
  DistanceResult distance(const Eigen::Vector3d& p_W) const override;
  DistanceResult distance(const Eigen::Vector3d& p_W,
                          const DistanceRequest& request) const override;
  /// The points' box grown by the radius.
  Aabb bounds() const override;
  ObstacleKind kind() const override { return ObstacleKind::kPoints; }

  double radius() const;
  const std::vector<Eigen::Vector3d>& points() const;
  /// Index of the point nearest p_W and the squared distance to it.
  std::size_t nearest(const Eigen::Vector3d& p_W, double* squared_distance) const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

/// The obstacle of a `points` spec: its file read, scaled and transformed,
/// with the spec's radius. Throws cannula::InputError naming the file.
std::shared_ptr<PointCloudObstacle> loadPointCloudObstacle(const ObstacleSpec& spec);

}  // namespace cannula::geometry
