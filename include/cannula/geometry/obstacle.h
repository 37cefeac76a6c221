/// @file
/// The obstacle interface: signed point distance, negative inside.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>

#include "cannula/geometry/triangle_mesh.h"

namespace cannula::geometry {

/// Axis-aligned box in world coordinates (scene units).
struct Aabb {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
};

/// Answer of a full distance query.
struct DistanceResult {
  /// Signed distance in scene units: > 0 outside, 0 on the boundary, < 0 inside.
  double distance = 0.0;
  /// Nearest point on the obstacle's boundary, world frame (valid when has_nearest).
  Eigen::Vector3d nearest_W = Eigen::Vector3d::Zero();
  /// Gradient of the signed distance at the query point (unit length where
  /// defined; zero where it is not, e.g. at a sphere's centre).
  Eigen::Vector3d gradient_W = Eigen::Vector3d::Zero();
  bool has_nearest = false;
};

/// An obstacle of the scene. Immutable once built: every query is const and
/// safe to call from several threads at once (no hidden mutable caches).
/// The signed distance must be 1-Lipschitz (|d(p) - d(q)| <= |p - q|): the
/// planner's validation relies on it to certify whole arcs from samples.
class Obstacle {
 public:
  virtual ~Obstacle() = default;

  /// Signed distance of p_W (world, scene units), negative inside.
  virtual double signedDistance(const Eigen::Vector3d& p_W) const = 0;

  /// Signed distance with the nearest boundary point and gradient where the
  /// obstacle has them. The default answers the distance alone.
  virtual DistanceResult distance(const Eigen::Vector3d& p_W) const {
    DistanceResult result;
    result.distance = signedDistance(p_W);
    return result;
  }

  /// A box containing the obstacle.
  virtual Aabb bounds() const = 0;

  /// The obstacle's boundary as triangles in world coordinates, for export
  /// and drawing, where it has one as loaded (meshes, tetrahedral meshes'
  /// boundaries); nothing for analytic shapes, which exporters tessellate.
  virtual std::optional<TriangleMesh> boundaryMesh() const { return std::nullopt; }

  /// The scene's type name ("sphere", "mesh", ...).
  virtual std::string type() const = 0;

  /// A name for messages: the scene's `name`, or type and index.
  const std::string& name() const { return name_; }
  void setName(std::string name) { name_ = std::move(name); }

 private:
  std::string name_;
};

}  // namespace cannula::geometry
