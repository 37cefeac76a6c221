#include "cannula/planner/problem.h"

#include <algorithm>
#include <cstdlib>

#include "cannula/core/error.h"
#include "cannula/geometry/loader.h"

namespace cannula::planner {

namespace {

geometry::ObstacleSet costObstacles(const io::Scene& scene, const geometry::ObstacleSet& exact,
                                    std::vector<geometry::DistanceFieldInfo>* fields) {
  const PlannerOptions& o = scene.planner;
  if (o.method == "paper" || !o.distance_fields) return exact;
  geometry::DistanceFieldOptions field;
  field.cell = o.field_cell;
  field.margin = o.field_margin;
  field.max_nodes = static_cast<std::size_t>(o.field_max_nodes);
  std::string cache = o.field_cache;
  if (cache.empty()) {
    if (const char* env = std::getenv("CANNULA_FIELD_CACHE")) cache = env;
  }
  return geometry::withDistanceFields(exact, scene.obstacles, field, cache, fields);
}

}  // namespace

Problem::Problem(io::Scene s)
    : scene(std::move(s)),
      model(scene.tubes, scene.base),
      obstacles(geometry::loadObstacles(scene.obstacles)),
      fields(),
      cost_obstacles(costObstacles(scene, obstacles, &fields)),
      planner(model, obstacles, cost_obstacles, scene.clearance, scene.planner) {}

std::unique_ptr<Problem> loadProblem(const std::string& path) {
  return std::make_unique<Problem>(io::loadScene(path));
}

}  // namespace cannula::planner
