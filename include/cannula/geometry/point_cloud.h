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
/// Signed distance, exact (inside, within the work budget below):
/// - outside and on the boundary: min_i |p - c_i| - r, from the nearest
///   point (a k-d tree, nanoflann);
/// - inside (min_i |p - c_i| < r only, so outside queries cost what they
///   did): minus the depth D, the distance from p to the nearest point q of
///   the complement C = {x : |x - c_i| >= r for all i}, i.e. of the union's
///   boundary. It can exceed r - |p - c_i| for every i where balls overlap.
///
/// Why the candidates below hold q. Let A = {i : |q - c_i| = r} (not empty:
/// q is on the boundary). Near q, C is the set where the constraints of A
/// hold, and q minimises |x - p| there, so also on S_A, the intersection of
/// A's spheres (a subset holding q). S_A is a sphere, a circle (two centres
/// less than 2r apart; a point when tangent) or at most two triple points
/// (three or more centres: never collinear, three spheres with collinear
/// distinct centres have no common point); the local minima of |x - p| on
/// them are: (a) the radial projection c_i + r (p - c_i) / |p - c_i|;
/// (b) on circle (i, j), p projected onto its plane and pushed radially to
/// it; (c) the triple points (on the normal of the centres' triangle
/// through its circumcentre, sqrt(r^2 - R_circ^2) either side). Where every
/// point of a sphere or circle is as near (p at c_i, or on the circle's
/// axis) one point of it is taken: when that one is covered the exposed part
/// is bounded by circles or triple points at the same distance, themselves
/// candidates. D is the least distance of a candidate not covered, that is
/// not inside a ball by more than 5e-11 r (|q - c_k|^2 < (1 - 1e-10) r^2;
/// the candidates lie on their spheres to rounding, so points where four or
/// more spheres meet, as on exact grids, stay valid).
///
/// Search: the balls with centres within R of p (R = 3r first). A candidate
/// at distance d can only be covered by balls within d + r of p, and the
/// boundary within D of p comes from such balls, so the answer among the
/// gathered balls (never more than the true one: their complement holds C)
/// is final when D + r < R; otherwise R grows (to
/// max(D + 1.5r, 1.5R)) and the search is done again. Pruning by lower
/// bounds against the best valid distance so far: sphere i's points are
/// s_i = |r - |p - c_i|| or more away (the radial projections by increasing
/// s_i, then the circles of spheres with s below the best), a circle's points
/// and so its triple points at least its nearest point's distance (the
/// triple points only of covered circles, by increasing distance). The cover
/// test tries the ball that covered the last candidate first.
///
/// Cost: outside, one nearest-point query as before. Inside, a radius search
/// and work growing with the number of balls within about D + r (quadratic in
/// the circles, cubic at worst in the triple points): a few microseconds
/// where balls overlap little, about 0.1 ms on a random cloud of spacing r.
///
/// Budget: so that no cloud makes a query (or a distance field's thousands
/// of them) run for seconds, an inside query gathers at most the 4096
/// nearest balls and does at most 2^23 units of work (a ball gathered or a
/// cover test 1, a pair or triple tried 16), about 50 ms at worst here. Past either (solid
/// blobs many radii deep, or clouds far denser than r), its answer is a
/// lower bound on the depth instead of the exact depth: the least of the
/// best candidate's distance, the lower bound of the features not yet tried
/// and the reach of the gathered balls less r, and never less than the depth
/// in the deepest single ball. Inside is a violation whatever the depth; with
/// `free_inside` the value is a lower bound on the clearance; so verdicts stay
/// conservative either way. distance() then points at the best candidate (or
/// the deepest ball's radial point) at that bound's distance.
///
/// Within the budget the signed distance dist(p, U) - dist(p, C) is
/// continuous (0 on the boundary) and 1-Lipschitz. With `free_inside` it is
/// negated as for any obstacle: the exact clearance inside the lumen. distance() gives the
/// nearest boundary point q, the gradient (p - q) / |p - q| outside and
/// (q - p) / |q - p| inside (both the direction of increasing signed
/// distance, unit length: p is never at q off the boundary) and as
/// primitive_id the index of a ball q lies on.
///
/// Thread safety: immutable after construction; queries are const and safe
/// from many threads (an inside query's buffers are thread_local).
class PointCloudObstacle final : public Obstacle {
 public:
  /// Throws std::invalid_argument for no points, a point that is not finite,
  /// or a radius that is not a positive finite number.
  PointCloudObstacle(std::vector<Eigen::Vector3d> points, double radius);
  ~PointCloudObstacle() override;

  double signedDistance(const Eigen::Vector3d& p_W) const override;
  /// With the nearest boundary point of the union and the unit gradient;
  /// primitive_id is the index of a point whose sphere holds it.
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
