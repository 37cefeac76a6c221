#include "cannula/visual/tube_surface.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include "cannula/core/math.h"

namespace cannula::visual {

geometry::TriangleMesh tubeSurface(const kinematics::Arc& arc, double radius,
                                   const TubeSurfaceOptions& options) {
  geometry::TriangleMesh mesh;
  if (!(arc.length > 0.0) || !(radius > 0.0)) return mesh;
  const int sides = std::max(3, options.sides);
  const double bend = arc.curvature * arc.length;
  const double step = options.max_bend_angle > 0.0 ? options.max_bend_angle : 0.05;
  const int segments = std::max(1, static_cast<int>(std::ceil(bend / step - 1e-9)));
  for (int j = 0; j <= segments; ++j) {
    const double t = arc.length * j / segments;
    const Eigen::Matrix3d R = arc.frame(t);
    const Eigen::Vector3d p = arc.point(t);
    for (int m = 0; m < sides; ++m) {
      const double phi = kTwoPi * m / sides;
      mesh.vertices.push_back(p + radius * (std::cos(phi) * R.col(0) + std::sin(phi) * R.col(1)));
    }
  }
  const int c0 = static_cast<int>(mesh.vertices.size());
  mesh.vertices.push_back(arc.point(0.0));
  mesh.vertices.push_back(arc.point(arc.length));
  const int c1 = c0 + 1;
  auto at = [sides](int j, int m) { return j * sides + (m % sides); };
  // Ring m runs counter-clockwise about the tangent, so (j,m), (j,m+1),
  // (j+1,m) has normal e_phi x t = e_r: outwards.
  for (int j = 0; j < segments; ++j) {
    for (int m = 0; m < sides; ++m) {
      mesh.triangles.push_back({at(j, m), at(j, m + 1), at(j + 1, m)});
      mesh.triangles.push_back({at(j, m + 1), at(j + 1, m + 1), at(j + 1, m)});
    }
  }
  for (int m = 0; m < sides; ++m) {
    mesh.triangles.push_back({c0, at(0, m + 1), at(0, m)});  // faces -tangent
    mesh.triangles.push_back({c1, at(segments, m), at(segments, m + 1)});
  }
  return mesh;
}

geometry::TriangleMesh icosphere(const Eigen::Vector3d& center_W, double radius, int subdivisions) {
  const double g = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0},
                                    {0, -1, g}, {0, 1, g}, {0, -1, -g}, {0, 1, -g},
                                    {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  for (auto& p : v) p.normalize();
  std::vector<std::array<int, 3>> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                       {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                       {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                       {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int s = 0; s < std::max(0, subdivisions); ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      const int i = static_cast<int>(v.size()) - 1;
      mid.emplace(key, i);
      return i;
    };
    std::vector<std::array<int, 3>> next;
    next.reserve(4 * f.size());
    for (const auto& t : f) {
      const int a = midpoint(t[0], t[1]), b = midpoint(t[1], t[2]), c = midpoint(t[2], t[0]);
      next.push_back({t[0], a, c});
      next.push_back({t[1], b, a});
      next.push_back({t[2], c, b});
      next.push_back({a, b, c});
    }
    f = std::move(next);
  }
  geometry::TriangleMesh mesh;
  mesh.vertices.reserve(v.size());
  for (const auto& p : v) mesh.vertices.push_back(center_W + radius * p);
  // Orient every face outwards (the unit-sphere normal of a face points away
  // from the centre), whatever the winding of the table above.
  for (auto t : f) {
    const Eigen::Vector3d n = (v[t[1]] - v[t[0]]).cross(v[t[2]] - v[t[0]]);
    if (n.dot(v[t[0]] + v[t[1]] + v[t[2]]) < 0.0) std::swap(t[1], t[2]);
    mesh.triangles.push_back(t);
  }
  return mesh;
}

std::vector<double> drawnTubeDiameters(const std::vector<kinematics::Tube>& tubes,
                                       double scene_diagonal, double one_mm) {
  double d = scene_diagonal > 0.0 && std::isfinite(scene_diagonal) ? 0.01 * scene_diagonal : one_mm;
  std::vector<double> out;
  for (const kinematics::Tube& tube : tubes) {
    out.push_back(tube.outer_diameter > 0.0 ? tube.outer_diameter : d);
    d *= 0.8;
  }
  return out;
}

double enclosedVolume(const geometry::TriangleMesh& mesh) {
  double six_v = 0.0;
  for (const auto& t : mesh.triangles)
    six_v += mesh.vertices[t[0]].dot(mesh.vertices[t[1]].cross(mesh.vertices[t[2]]));
  return six_v / 6.0;
}

}  // namespace cannula::visual
