#include "cannula/planner/problem.h"

#include <algorithm>
#include <cstdlib>
#include <sstream>

#include "cannula/core/error.h"
#include "cannula/geometry/loader.h"

namespace cannula::planner {

namespace {

// A file's obstacle, scaled and transformed, is held to the magnitudes of the
// scene's own numbers (io::kMaxSceneMagnitude): vertices of 1e100 or FLT_MAX,
// or an octomap of resolution 2147483647, are bad input like a coordinate of
// 1e100 in the scene, before any distance field or search computes with
// them. (Spheres are their checked center and radius.)
geometry::ObstacleSet checkedObstacles(const io::Scene& scene) {
  geometry::ObstacleSet set = geometry::loadObstacles(scene.obstacles);
  for (std::size_t j = 0; j < set.size() && j < scene.obstacles.size(); ++j) {
    const geometry::ObstacleSpec& spec = scene.obstacles[j];
    if (spec.file.empty()) continue;
    const geometry::Aabb box = set[j].bounds();
    const bool finite = box.min.allFinite() && box.max.allFinite();
    const double reach =
        finite ? std::max(box.min.cwiseAbs().maxCoeff(), box.max.cwiseAbs().maxCoeff()) : 0.0;
    if (finite && reach <= io::kMaxSceneMagnitude) continue;
    std::ostringstream what;
    what.precision(3);
    what << "\"" << spec.file << "\" (scaled and transformed) reaches ";
    if (finite)
      what << reach << " scene units from the origin";
    else
      what << "coordinates that are not finite numbers";
    what << "; every coordinate must be within 1e9 scene units";
    throwInputError(spec.scene_file, spec.key, what.str());
  }
  return set;
}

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
      obstacles(checkedObstacles(scene)),
      fields(),
      cost_obstacles(costObstacles(scene, obstacles, &fields)),
      planner(model, obstacles, cost_obstacles, scene.clearance, scene.planner) {}

std::unique_ptr<Problem> loadProblem(const std::string& path) {
  return std::make_unique<Problem>(io::loadScene(path));
}

}  // namespace cannula::planner
