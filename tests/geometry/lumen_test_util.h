// A synthetic lumen for the free_inside tests: a straight trunk that
// forks into two branches bent in different planes (a bent cylinder with a
// bifurcation), cut flat at its three ends, as an implicit function and as
// a closed triangle mesh by marching tetrahedra; the same mesh with the flat
// end caps removed is what a segmentation tool writes for a cut vessel.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <functional>
#include <map>
#include <vector>

#include "cannula/geometry/triangle_mesh.h"

namespace cannula::test {

using geometry::TriangleMesh;

/// Lengths in mm. Trunk: the z axis from z = -20 to the fork at z = 20.
/// Branch A bends towards +x (radius 50, in the xz plane), branch B towards
/// -y (radius 40, in the yz plane), each over 60 degrees. The lumen is
/// within `radius` of the centreline, cut by three planes: z >= -15, and
/// one across each branch's end.
struct ForkedLumen {
  double radius = 6.0;
  std::vector<Eigen::Vector3d> centreline_a, centreline_b;  // polylines from the fork
  struct Plane {
    Eigen::Vector3d normal;  // outward from the lumen
    double offset;           // the lumen is normal . p <= offset
  };
  std::vector<Plane> ends;

  static constexpr double kFork = 20.0;
  static constexpr double kBottom = -15.0;

  /// Centre of branch A (bend radius 50 towards +x) at angle theta (rad).
  static Eigen::Vector3d branchA(double theta) {
    return {50.0 * (1.0 - std::cos(theta)), 0.0, kFork + 50.0 * std::sin(theta)};
  }
  /// Centre of branch B (bend radius 40 towards -y) at angle theta.
  static Eigen::Vector3d branchB(double theta) {
    return {0.0, -40.0 * (1.0 - std::cos(theta)), kFork + 40.0 * std::sin(theta)};
  }

  ForkedLumen() {
    const double end = 60.0 * M_PI / 180.0;
    for (int k = 0; k <= 120; ++k) {
      centreline_a.push_back(branchA(end * k / 120.0));
      centreline_b.push_back(branchB(end * k / 120.0));
    }
    // Cuts across each branch at 55 degrees: the tangent there is the normal.
    const double cut = 55.0 * M_PI / 180.0;
    const Eigen::Vector3d ta(std::sin(cut), 0.0, std::cos(cut));
    const Eigen::Vector3d tb(0.0, -std::sin(cut), std::cos(cut));
    ends = {{Eigen::Vector3d(0, 0, -1), -kBottom},
            {ta, ta.dot(branchA(cut))},
            {tb, tb.dot(branchB(cut))}};
  }

  static double segmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                const Eigen::Vector3d& b) {
    const Eigen::Vector3d ab = b - a;
    const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    return (p - (a + t * ab)).norm();
  }

  /// Distance to the centreline (trunk and both branches).
  double centrelineDistance(const Eigen::Vector3d& p) const {
    double d = segmentDistance(p, Eigen::Vector3d(0, 0, -40), Eigen::Vector3d(0, 0, kFork));
    for (const auto* line : {&centreline_a, &centreline_b})
      for (std::size_t k = 0; k + 1 < line->size(); ++k)
        d = std::min(d, segmentDistance(p, (*line)[k], (*line)[k + 1]));
    return d;
  }

  /// Negative inside the lumen; max(tube, planes): its zero set is the
  /// surface (not a distance where a plane cuts the tube, but of its sign).
  double implicit(const Eigen::Vector3d& p) const {
    double f = centrelineDistance(p) - radius;
    for (const Plane& e : ends) f = std::max(f, e.normal.dot(p) - e.offset);
    return f;
  }

  /// On one of the end planes (within tol).
  bool onEnd(const Eigen::Vector3d& p, double tol) const {
    for (const Plane& e : ends)
      if (std::abs(e.normal.dot(p) - e.offset) < tol) return true;
    return false;
  }
};

/// The zero set of f (negative inside) on the grid [lo, hi] of spacing h by
/// marching tetrahedra (six a cube, the Freudenthal split, so the surface is
/// watertight), wound counter-clockwise seen from outside (f > 0). Vertices
/// are shared between neighbouring tetrahedra. f must be positive on the
/// grid's boundary; values within 1e-9 of zero are moved to +1e-9.
inline TriangleMesh marchingTetrahedra(const std::function<double(const Eigen::Vector3d&)>& f,
                                       const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                                       double h) {
  const Eigen::Vector3i n = ((hi - lo) / h).array().ceil().cast<int>() + 1;
  auto id = [&](int i, int j, int k) {
    return (static_cast<long long>(k) * n.y() + j) * n.x() + i;
  };
  auto pos = [&](long long node) {
    const long long i = node % n.x(), j = (node / n.x()) % n.y(), k = node / (n.x() * n.y());
    return Eigen::Vector3d(lo + h * Eigen::Vector3d(double(i), double(j), double(k)));
  };
  std::vector<double> value(static_cast<std::size_t>(n.x()) * n.y() * n.z());
  for (int k = 0; k < n.z(); ++k)
    for (int j = 0; j < n.y(); ++j)
      for (int i = 0; i < n.x(); ++i) {
        double v = f(pos(id(i, j, k)));
        if (std::abs(v) < 1e-9) v = 1e-9;
        value[static_cast<std::size_t>(id(i, j, k))] = v;
      }
  TriangleMesh mesh;
  std::map<std::pair<long long, long long>, int> edge_vertex;
  auto vertexOn = [&](long long a, long long b) {
    const std::pair<long long, long long> key = a < b ? std::make_pair(a, b) : std::make_pair(b, a);
    auto it = edge_vertex.find(key);
    if (it != edge_vertex.end()) return it->second;
    const double va = value[static_cast<std::size_t>(a)], vb = value[static_cast<std::size_t>(b)];
    const double t = va / (va - vb);
    mesh.vertices.push_back(pos(a) + t * (pos(b) - pos(a)));
    const int index = static_cast<int>(mesh.vertices.size()) - 1;
    edge_vertex.emplace(key, index);
    return index;
  };
  // A triangle wound so that its normal points towards `outward`.
  auto emit = [&](int a, int b, int c, const Eigen::Vector3d& outward) {
    const Eigen::Vector3d& A = mesh.vertices[a];
    const Eigen::Vector3d normal = (mesh.vertices[b] - A).cross(mesh.vertices[c] - A);
    if (normal.dot(outward) < 0) std::swap(b, c);
    mesh.triangles.push_back({a, b, c});
  };
  // The six tetrahedra of a cube along its main diagonal 0-7 (corner bit
  // i: x, bit 2 i: y, bit 4 i: z).
  static const int kTets[6][4] = {{0, 1, 3, 7}, {0, 3, 2, 7}, {0, 2, 6, 7},
                                  {0, 6, 4, 7}, {0, 4, 5, 7}, {0, 5, 1, 7}};
  for (int k = 0; k + 1 < n.z(); ++k)
    for (int j = 0; j + 1 < n.y(); ++j)
      for (int i = 0; i + 1 < n.x(); ++i) {
        long long corner[8];
        for (int c = 0; c < 8; ++c) corner[c] = id(i + (c & 1), j + ((c >> 1) & 1), k + (c >> 2));
        for (const auto& tet : kTets) {
          std::vector<long long> in, out;
          for (int c : tet)
            (value[static_cast<std::size_t>(corner[c])] < 0 ? in : out).push_back(corner[c]);
          if (in.empty() || out.empty()) continue;
          Eigen::Vector3d centre_in = Eigen::Vector3d::Zero(), centre_out = centre_in;
          for (long long v : in) centre_in += pos(v) / double(in.size());
          for (long long v : out) centre_out += pos(v) / double(out.size());
          const Eigen::Vector3d outward = centre_out - centre_in;
          if (in.size() == 1 || out.size() == 1) {
            const long long apex = in.size() == 1 ? in[0] : out[0];
            const std::vector<long long>& rest = in.size() == 1 ? out : in;
            emit(vertexOn(apex, rest[0]), vertexOn(apex, rest[1]), vertexOn(apex, rest[2]),
                 outward);
          } else {
            const int a = vertexOn(in[0], out[0]), b = vertexOn(in[0], out[1]),
                      c = vertexOn(in[1], out[1]), d = vertexOn(in[1], out[0]);
            emit(a, b, c, outward);
            emit(a, c, d, outward);
          }
        }
      }
  return mesh;
}

/// The lumen as a closed mesh (cell 1 mm), ends flat.
inline TriangleMesh forkedLumenMesh(const ForkedLumen& lumen, double cell = 1.0) {
  return marchingTetrahedra([&](const Eigen::Vector3d& p) { return lumen.implicit(p); },
                            Eigen::Vector3d(-10, -32, -18), Eigen::Vector3d(34, 10, 72), cell);
}

/// The mesh without the triangles on its flat end planes: open at its three
/// ends, as a cut vessel exported from a segmentation.
inline TriangleMesh withoutEnds(const TriangleMesh& mesh, const ForkedLumen& lumen) {
  TriangleMesh open;
  open.vertices = mesh.vertices;
  for (const auto& t : mesh.triangles) {
    bool flat = true;
    for (int v : t) flat = flat && lumen.onEnd(mesh.vertices[v], 1e-6);
    if (!flat) open.triangles.push_back(t);
  }
  return open;
}

}  // namespace cannula::test
