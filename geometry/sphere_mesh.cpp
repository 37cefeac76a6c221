#include "cannula/geometry/sphere_mesh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <utility>

#include "cannula/core/error.h"
#include "cannula/core/math.h"

namespace cannula::geometry {

TriangleMesh sphereMesh(const Eigen::Vector3d& center_W, double radius, int rings) {
  if (rings < 2) throwInputError("", "rings", "expected at least 2");
  const int meridians = 2 * rings;
  TriangleMesh m;
  m.vertices.push_back(center_W + Eigen::Vector3d(0, 0, radius));  // north pole
  for (int i = 1; i < rings; ++i) {
    const double polar = kPi * i / rings;
    for (int j = 0; j < meridians; ++j) {
      const double az = 2.0 * kPi * j / meridians;
      m.vertices.push_back(center_W + radius * Eigen::Vector3d(std::sin(polar) * std::cos(az),
                                                               std::sin(polar) * std::sin(az),
                                                               std::cos(polar)));
    }
  }
  m.vertices.push_back(center_W - Eigen::Vector3d(0, 0, radius));  // south pole
  const int south = static_cast<int>(m.vertices.size()) - 1;
  auto ring = [&](int i, int j) { return 1 + (i - 1) * meridians + (j % meridians); };
  auto add = [&](int a, int b, int c) {
    // Outward: the normal points away from the centre.
    const Eigen::Vector3d n = (m.vertices[b] - m.vertices[a]).cross(m.vertices[c] - m.vertices[a]);
    const Eigen::Vector3d mid = (m.vertices[a] + m.vertices[b] + m.vertices[c]) / 3.0 - center_W;
    if (n.dot(mid) < 0) std::swap(b, c);
    m.triangles.push_back({a, b, c});
  };
  for (int j = 0; j < meridians; ++j) {
    add(0, ring(1, j), ring(1, j + 1));
    add(south, ring(rings - 1, j), ring(rings - 1, j + 1));
    for (int i = 1; i + 1 < rings; ++i) {
      add(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1));
      add(ring(i, j), ring(i + 1, j + 1), ring(i, j + 1));
    }
  }
  return m;
}

int sphereRingsForTriangles(long triangles) {
  // 4 r (r - 1) = T  =>  r = (1 + sqrt(1 + T)) / 2.
  const double r = 0.5 * (1.0 + std::sqrt(1.0 + std::max(0L, triangles)));
  int best = 2;
  for (int c = std::max(2, int(std::floor(r)) - 1); c <= int(std::ceil(r)) + 1; ++c)
    if (std::abs(4L * c * (c - 1) - triangles) < std::abs(4L * best * (best - 1) - triangles))
      best = c;
  return best;
}

}  // namespace cannula::geometry
