#include "cannula/visual/tube_surface.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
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
