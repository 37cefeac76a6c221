// Private to the geometry layer: the nearest point of a triangle to a point
// and the solid angle a triangle subtends, shared by MeshObstacle, its
// triangle tree and the distance field builder.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace cannula::geometry::detail {

/// Where on a triangle its nearest point lies.
enum class Feature { kFace, kVertex, kEdge };
struct TrianglePoint {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Feature feature = Feature::kFace;
  int index = 0;  ///< vertex 0..2, or edge k from corner k to corner k+1
};

// The nearest point of the three edges (a zero-length edge is its vertex).
inline TrianglePoint closestOnEdges(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                    const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d* corner[3] = {&a, &b, &c};
  TrianglePoint best{a, Feature::kVertex, 0};
  double best_d2 = INFINITY;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d &x = *corner[k], &y = *corner[(k + 1) % 3];
    const Eigen::Vector3d e = y - x;
    const double l2 = e.squaredNorm();
    const double s = l2 > 0 ? std::clamp((p - x).dot(e) / l2, 0.0, 1.0) : 0.0;
    TrianglePoint here;
    if (s <= 0.0) {
      here = {x, Feature::kVertex, k};
    } else if (s >= 1.0) {
      here = {y, Feature::kVertex, (k + 1) % 3};
    } else {
      here = {x + s * e, Feature::kEdge, k};
    }
    const double d2 = (p - here.point).squaredNorm();
    if (d2 < best_d2) best_d2 = d2, best = here;
  }
  return best;
}

// A triangle whose width is under 1e-3 of its longest edge (a sliver, or
// collinear corners): Ericson's region tests and barycentric weights below
// lose about 1 / width^2 of their precision, so the nearest of its edges and
// of the foot of p on its plane (when inside) is taken instead. The plane's
// normal is the cross product at the corner opposite the longest edge (the
// two shorter edges: the smallest rounding); the foot is trusted only when
// inside by all three edges, and near an edge the edge's own point is as near.
inline TrianglePoint closestOnSliver(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                     const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  using Vec3 = Eigen::Vector3d;
  const TrianglePoint edge = closestOnEdges(p, a, b, c);
  const Vec3* corner[3] = {&a, &b, &c};
  int opposite = 0;  // the corner opposite the longest edge
  double longest2 = -1;
  for (int k = 0; k < 3; ++k) {
    const double l2 = (*corner[(k + 2) % 3] - *corner[(k + 1) % 3]).squaredNorm();
    if (l2 > longest2) longest2 = l2, opposite = k;
  }
  const Vec3& v = *corner[opposite];
  const Vec3 n = (*corner[(opposite + 1) % 3] - v).cross(*corner[(opposite + 2) % 3] - v);
  const double n2 = n.squaredNorm();
  if (!(n2 > 0) || !std::isfinite(n2)) return edge;
  const Vec3 foot = p - (n.dot(p - v) / n2) * n;
  for (int k = 0; k < 3; ++k) {
    const Vec3 &x = *corner[k], &y = *corner[(k + 1) % 3];
    if (n.dot((y - x).cross(foot - x)) < 0) return edge;
  }
  const TrianglePoint face{foot, Feature::kFace, 0};
  return (p - edge.point).squaredNorm() <= (p - face.point).squaredNorm() ? edge : face;
}

// Ericson, Real-Time Collision Detection, 5.1.5: the Voronoi region decides
// the feature, so the feature and the point always agree. Slivers (see
// closestOnSliver) are measured by their edges and plane instead: a
// zero-area triangle's points are its edges'.
inline TrianglePoint closestOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  using Vec3 = Eigen::Vector3d;
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  // Vertex regions are decided by dot products alone, exact for any shape.
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {a, Feature::kVertex, 0};
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {b, Feature::kVertex, 1};
  {
    const double longest2 = std::max({ab.squaredNorm(), ac.squaredNorm(), (c - b).squaredNorm()});
    if (!(ab.cross(ac).squaredNorm() >= 1e-6 * longest2 * longest2))
      return closestOnSliver(p, a, b, c);
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return {a + (d1 / (d1 - d3)) * ab, Feature::kEdge, 0};
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {c, Feature::kVertex, 2};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return {a + (d2 / (d2 - d6)) * ac, Feature::kEdge, 2};
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return {b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b), Feature::kEdge, 1};
  const double denom = 1.0 / (va + vb + vc);
  const TrianglePoint face{a + ab * (vb * denom) + ac * (vc * denom), Feature::kFace, 0};
  if (face.point.allFinite()) return face;
  return closestOnEdges(p, a, b, c);  // overflow far away: no worse than the edges
}

/// Solid angle subtended at p by the triangle (a, b, c), signed: positive
/// when p is behind it (on the side its counter-clockwise normal points
/// away from), so the solid angles of a closed outward surface sum to 4 pi
/// inside and 0 outside. Van Oosterom and Strackee (1983).
inline double solidAngle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                         const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d x = a - p, y = b - p, z = c - p;
  const double lx = x.norm(), ly = y.norm(), lz = z.norm();
  const double numerator = x.dot(y.cross(z));
  const double denominator = lx * ly * lz + x.dot(y) * lz + y.dot(z) * lx + z.dot(x) * ly;
  return 2.0 * std::atan2(numerator, denominator);
}

}  // namespace cannula::geometry::detail
