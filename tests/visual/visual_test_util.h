// Shared by the visual tests: a plan in the bundled example scene, and a mesh
// obstacle stand-in that serves a given triangle surface.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <utility>

#include "cannula/evaluation/problem.h"
#include "cannula/geometry/obstacle.h"

namespace cannula::visual::test {

/// Serves `mesh` as its boundary; distances are those of its bounding box
/// centre's ball (never queried by the visual code).
class SurfaceObstacle final : public geometry::Obstacle {
 public:
  SurfaceObstacle(geometry::TriangleMesh mesh, std::string name) : mesh_(std::move(mesh)) {
    setName(std::move(name));
    box_.min = box_.max = mesh_.vertices.front();
    for (const auto& p : mesh_.vertices) {
      box_.min = box_.min.cwiseMin(p);
      box_.max = box_.max.cwiseMax(p);
    }
  }
  double signedDistance(const Eigen::Vector3d& p) const override {
    return (p - 0.5 * (box_.min + box_.max)).norm();
  }
  geometry::Aabb bounds() const override { return box_; }
  std::optional<geometry::TriangleMesh> boundaryMesh() const override { return mesh_; }
  geometry::ObstacleKind kind() const override { return geometry::ObstacleKind::kMesh; }

 private:
  geometry::TriangleMesh mesh_;
  geometry::Aabb box_;
};

/// Directed edge counts of a triangle mesh: (a, b) -> times a triangle runs a -> b.
inline std::map<std::pair<int, int>, int> directedEdges(const geometry::TriangleMesh& m) {
  std::map<std::pair<int, int>, int> edges;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) ++edges[{t[k], t[(k + 1) % 3]}];
  return edges;
}

/// Every edge borders exactly two triangles, traversed in opposite directions.
inline bool closedAndConsistent(const geometry::TriangleMesh& m) {
  const auto edges = directedEdges(m);
  for (const auto& [e, n] : edges) {
    if (n != 1) return false;
    const auto back = edges.find({e.second, e.first});
    if (back == edges.end() || back->second != 1) return false;
  }
  return !edges.empty();
}

}  // namespace cannula::visual::test
