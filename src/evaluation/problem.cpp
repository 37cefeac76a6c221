#include "cannula/evaluation/problem.h"

#include "cannula/geometry/loader.h"

namespace cannula::evaluation {

namespace {

bool buildsFields(const io::Scene& scene, const ProblemOptions& options) {
  const PlannerOptions& o = scene.planner;
  return o.method != planner::Method::kPaper && o.distance_fields && options.distance_fields;
}

geometry::ObstacleSet exactObstacles(const io::Scene& scene, const ProblemOptions& options) {
  const DiskCache cache = problemCache(scene, options);
  return geometry::loadObstacles(scene.obstacles, &cache);
}

geometry::ObstacleSet costObstacles(const io::Scene& scene, const ProblemOptions& options,
                                    const geometry::ObstacleSet& exact,
                                    std::vector<geometry::DistanceFieldInfo>* fields) {
  const PlannerOptions& o = scene.planner;
  if (!buildsFields(scene, options)) return exact;
  geometry::DistanceFieldOptions field;
  field.cell = o.field_cell;
  field.margin = o.field_margin;
  field.max_nodes = static_cast<std::size_t>(o.field_max_nodes);
  return geometry::withDistanceFields(exact, scene.obstacles, field, problemCache(scene, options),
                                      fields);
}

}  // namespace

// Only planning work caches: export and render (no fields) load meshes
// once and would only fill the cache.
DiskCache problemCache(const io::Scene& scene, const ProblemOptions& options) {
  const PlannerOptions& o = scene.planner;
  if (!options.field_cache || !o.use_field_cache || !buildsFields(scene, options))
    return DiskCache();
  return DiskCache(o.field_cache.empty() ? options.default_field_cache : o.field_cache,
                   options.field_cache_max_bytes);
}

Problem::Problem(io::Scene s, const ProblemOptions& options)
    : scene(std::move(s)),
      model(scene.tubes, scene.base),
      obstacles(exactObstacles(scene, options)),
      fields(),
      cost_obstacles(costObstacles(scene, options, obstacles, &fields)),
      planner(model, obstacles, cost_obstacles, scene.clearance, scene.planner) {}

std::unique_ptr<Problem> loadProblem(const std::string& path, const ProblemOptions& options) {
  return std::make_unique<Problem>(io::loadScene(path), options);
}

}  // namespace cannula::evaluation
