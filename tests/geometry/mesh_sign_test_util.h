// Meshes for the sign tests (tests/geometry/test_mesh_sign.cpp and
// tests/planner/test_mesh_sign_plans.cpp): closed spheres with zero-area and
// tiny slivers that close them, a sphere with a hole, flipped triangles.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <random>
#include <utility>
#include <vector>

#include "geometry/mesh_test_util.h"

namespace cannula::test {

/// An icosphere (radius R about c) in which `count` triangles (a, b, c_) have
/// their edge ab split at m = the midpoint raised by `offset` along the
/// outward radius: (a, m, c_) and (m, b, c_) replace it and the sliver
/// (a, b, m) closes the gap to the neighbour across ab, so the mesh stays
/// closed and consistently oriented. offset 0: the sliver has zero area
/// (collinear corners, up to the midpoint's rounding); a tiny offset: the
/// sliver's area is about |ab| offset / 2. Slivers are spread over the sphere.
inline TriangleMesh sliveredSphere(int levels, double R, const Eigen::Vector3d& centre,
                                   const std::vector<double>& offsets) {
  TriangleMesh m = icosphere(levels, R, centre);
  const std::size_t n = m.triangles.size();
  std::vector<std::pair<int, int>> split;  // undirected edges already split
  std::vector<std::size_t> changed;
  std::size_t f = 13;
  for (std::size_t s = 0; s < offsets.size(); ++s) {
    auto unused = [&](std::size_t g) {
      const auto& t = m.triangles[g];
      return std::find(changed.begin(), changed.end(), g) == changed.end() &&
             std::find(split.begin(), split.end(),
                       std::make_pair(std::min(t[0], t[1]), std::max(t[0], t[1]))) == split.end();
    };
    do f = (f + 7919) % n;  // spread over the sphere
    while (!unused(f));
    changed.push_back(f);
    const std::array<int, 3> t = m.triangles[f];
    split.emplace_back(std::min(t[0], t[1]), std::max(t[0], t[1]));
    const Eigen::Vector3d& a = m.vertices[t[0]];
    const Eigen::Vector3d& b = m.vertices[t[1]];
    const Eigen::Vector3d mid = 0.5 * (a + b);
    m.vertices.push_back(mid + offsets[s] * (mid - centre).normalized());
    const int k = static_cast<int>(m.vertices.size()) - 1;
    m.triangles[f] = {t[0], k, t[2]};
    m.triangles.push_back({k, t[1], t[2]});
    m.triangles.push_back({t[0], t[1], k});  // the sliver
  }
  return m;
}

/// An icosphere (radius R about c) without the triangles whose centroid lies
/// above `cut` R along +z: a hole at the north pole (a simple boundary loop).
inline TriangleMesh holedSphere(int levels, double R, const Eigen::Vector3d& centre, double cut) {
  TriangleMesh m = icosphere(levels, R, centre);
  std::vector<std::array<int, 3>> kept;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d g = (m.vertices[t[0]] + m.vertices[t[1]] + m.vertices[t[2]]) / 3.0;
    if ((g - centre).z() <= cut * R) kept.push_back(t);
  }
  m.triangles = kept;
  return m;
}

/// Every `stride`-th triangle reversed.
inline TriangleMesh flipped(TriangleMesh m, int stride) {
  for (std::size_t f = 0; f < m.triangles.size(); f += static_cast<std::size_t>(stride))
    std::swap(m.triangles[f][1], m.triangles[f][2]);
  return m;
}

/// The same mesh with every vertex scaled by s (about the origin).
inline TriangleMesh scaled(TriangleMesh m, double s) {
  for (auto& v : m.vertices) v *= s;
  return m;
}

/// Generalised winding number by brute force: the solid angles of every
/// triangle (Van Oosterom and Strackee 1983) over 4 pi.
inline double bruteWindingNumber(const TriangleMesh& m, const Eigen::Vector3d& p) {
  double total = 0;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d a = m.vertices[t[0]] - p, b = m.vertices[t[1]] - p,
                          c = m.vertices[t[2]] - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    total += 2 * std::atan2(a.dot(b.cross(c)),
                            la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb);
  }
  return total / (4 * M_PI);
}

/// Distance to the nearest triangle by brute force, in long double: the
/// plane distance when the projection falls inside, else the nearest edge.
inline double bruteDistance(const TriangleMesh& m, const Eigen::Vector3d& p_in) {
  using V = Eigen::Matrix<long double, 3, 1>;
  const V p = p_in.cast<long double>();
  long double best = INFINITY;
  for (const auto& t : m.triangles) {
    const V a = m.vertices[t[0]].cast<long double>(), b = m.vertices[t[1]].cast<long double>(),
            c = m.vertices[t[2]].cast<long double>();
    auto seg = [&](const V& x, const V& y) {
      const long double l2 = (y - x).squaredNorm();
      long double s = l2 > 0 ? (p - x).dot(y - x) / l2 : 0;
      s = std::clamp<long double>(s, 0, 1);
      return (p - (x + s * (y - x))).squaredNorm();
    };
    long double d2 = std::min({seg(a, b), seg(b, c), seg(c, a)});
    const V n = (b - a).cross(c - a);
    const long double n2 = n.squaredNorm();
    if (n2 > 0) {
      const V q = p - n.dot(p - a) / n2 * n;
      const long double u = (c - b).cross(q - b).dot(n), v = (a - c).cross(q - c).dot(n),
                        w = (b - a).cross(q - a).dot(n);
      if (u >= 0 && v >= 0 && w >= 0) d2 = std::min(d2, (p - q).squaredNorm());
    }
    best = std::min(best, d2);
  }
  return static_cast<double>(std::sqrt(best));
}

inline Eigen::Vector3d randomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  return Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
}

}  // namespace cannula::test
