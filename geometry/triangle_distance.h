// Private to the geometry layer: the nearest point of a triangle to a point,
// shared by MeshObstacle and the distance field builder.
#pragma once

#include <Eigen/Core>

namespace cannula::geometry::detail {

/// Where on a triangle its nearest point lies.
enum class Feature { kFace, kVertex, kEdge };
struct TrianglePoint {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Feature feature = Feature::kFace;
  int index = 0;  ///< vertex 0..2, or edge k from corner k to corner k+1
};

// Ericson, Real-Time Collision Detection, 5.1.5: the Voronoi region decides
// the feature, so the feature and the point always agree.
inline TrianglePoint closestOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  using Vec3 = Eigen::Vector3d;
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {a, Feature::kVertex, 0};
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {b, Feature::kVertex, 1};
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
  return {a + ab * (vb * denom) + ac * (vc * denom), Feature::kFace, 0};
}

}  // namespace cannula::geometry::detail
