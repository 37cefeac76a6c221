/// @file
/// The obstacle interface: signed point distance, negative inside.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>

#include "cannula/geometry/obstacle_spec.h"
#include "cannula/geometry/triangle_mesh.h"

namespace cannula::geometry {

/// Axis-aligned box in world coordinates (scene units).
struct Aabb {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
};

/// What a distance query asks for (after FCL's DistanceRequest). The
/// default asks for the signed distance alone, exactly.
struct DistanceRequest {
  /// Also the nearest boundary point (DistanceResult::nearest_W).
  bool nearest_point = false;
  /// Also the gradient of the signed distance (DistanceResult::gradient_W).
  bool gradient = false;
  /// Scene units. Where the true signed distance d(p) exceeds it, the query
  /// may stop early and answer any distance in [upper_bound, d(p)] (so
  /// still a lower bound on d, and positive when the bound is), with
  /// primitive_id -1 and neither nearest point nor gradient. Where d(p) <=
  /// upper_bound (every point inside, for a bound >= 0) the answer is the
  /// one an unbounded query gives. +inf: always exact.
  double upper_bound = std::numeric_limits<double>::infinity();

  /// Nearest point and gradient, no bound: what distance(p) answers.
  static DistanceRequest full() { return {true, true, std::numeric_limits<double>::infinity()}; }
  /// The distance alone, exact up to `bound`.
  static DistanceRequest bounded(double bound) { return {false, false, bound}; }
};

/// Answer of a distance query (after FCL's DistanceResult).
struct DistanceResult {
  /// Signed distance in scene units: > 0 outside, 0 on the boundary, < 0 inside.
  /// Under a finite DistanceRequest::upper_bound, see there.
  double distance = 0.0;
  /// Nearest point on the obstacle's boundary, world frame (valid when has_nearest).
  Eigen::Vector3d nearest_W = Eigen::Vector3d::Zero();
  /// Gradient of the signed distance at the query point (valid when
  /// has_gradient): unit length where defined for exact obstacles (zero
  /// where it is not, e.g. at a sphere's centre); the interpolant's for a
  /// distance field.
  Eigen::Vector3d gradient_W = Eigen::Vector3d::Zero();
  bool has_nearest = false;
  bool has_gradient = false;
  /// The primitive the distance was measured to, where the obstacle has
  /// primitives: for meshes (tetrahedral ones too) an index into
  /// boundaryMesh()'s triangles; 0 for a sphere; -1 when none (octrees,
  /// distance fields, an answer cut off by the upper bound).
  int primitive_id = -1;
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
  /// obstacle has them: distance(p_W, DistanceRequest::full()). The default
  /// answers the distance alone.
  virtual DistanceResult distance(const Eigen::Vector3d& p_W) const {
    DistanceResult result;
    result.distance = signedDistance(p_W);
    return result;
  }

  /// The query as `request` asks (see DistanceRequest for the contract of
  /// its upper bound). The result's has_nearest / has_gradient say what was
  /// filled in: never more than the obstacle has, possibly more than asked.
  /// The default answers from distance(p_W) when a nearest point or gradient
  /// is asked, else from signedDistance(p_W), ignoring the bound (which the
  /// contract allows); obstacles with a search that can stop early override it.
  virtual DistanceResult distance(const Eigen::Vector3d& p_W,
                                  const DistanceRequest& request) const {
    if (request.nearest_point || request.gradient) return distance(p_W);
    DistanceResult result;
    result.distance = signedDistance(p_W);
    return result;
  }

  /// A box containing the obstacle, and so its boundary; for an obstacle
  /// that is not boundedByBox(), only its boundary (and the free space it
  /// encloses).
  virtual Aabb bounds() const = 0;

  /// true (the usual): the obstacle lies within bounds(), so a point's
  /// distance to the box is a lower bound on its distance to the obstacle.
  /// false for an obstacle that fills all space outside a surface (a
  /// `free_inside` lumen, ComplementObstacle): no bound may be taken from the
  /// box, and every point outside it is inside the obstacle.
  virtual bool boundedByBox() const { return true; }

  /// The obstacle's boundary as triangles in world coordinates, for export
  /// and drawing, where it has one as loaded (meshes, tetrahedral meshes'
  /// boundaries); nothing for analytic shapes, which exporters tessellate.
  virtual std::optional<TriangleMesh> boundaryMesh() const { return std::nullopt; }

  /// What the obstacle is (the scene's type); kOther for obstacles built in code.
  virtual ObstacleKind kind() const = 0;
  /// kindName(kind()): "sphere", "mesh", "tetmesh", "octomap", "labelmap"
  /// or "other".
  std::string type() const { return kindName(kind()); }

  /// A name for messages: the scene's `name`, or type and index.
  const std::string& name() const { return name_; }
  void setName(std::string name) { name_ = std::move(name); }

 private:
  std::string name_;
};

}  // namespace cannula::geometry
