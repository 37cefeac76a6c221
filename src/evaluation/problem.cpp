#include "cannula/evaluation/problem.h"

#include "cannula/geometry/loader.h"

namespace cannula::evaluation {

namespace {

geometry::ObstacleSet costObstacles(const io::Scene& scene, const ProblemOptions& options,
                                    const geometry::ObstacleSet& exact,
                                    std::vector<geometry::DistanceFieldInfo>* fields) {
  const PlannerOptions& o = scene.planner;
  if (o.method == planner::Method::kPaper || !o.distance_fields || !options.distance_fields)
    return exact;
  geometry::DistanceFieldOptions field;
  field.cell = o.field_cell;
  field.margin = o.field_margin;
  field.max_nodes = static_cast<std::size_t>(o.field_max_nodes);
  const std::string& cache = o.field_cache.empty() ? options.default_field_cache : o.field_cache;
  return geometry::withDistanceFields(exact, scene.obstacles, field, cache, fields);
}

}  // namespace

Problem::Problem(io::Scene s, const ProblemOptions& options)
    : scene(std::move(s)),
      model(scene.tubes, scene.base),
      obstacles(geometry::loadObstacles(scene.obstacles)),
      fields(),
      cost_obstacles(costObstacles(scene, options, obstacles, &fields)),
      planner(model, obstacles, cost_obstacles, scene.clearance, scene.planner) {}

std::unique_ptr<Problem> loadProblem(const std::string& path, const ProblemOptions& options) {
  return std::make_unique<Problem>(io::loadScene(path), options);
}

}  // namespace cannula::evaluation
