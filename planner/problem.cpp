#include "cannula/planner/problem.h"

#include "cannula/geometry/loader.h"

namespace cannula::planner {

Problem::Problem(io::Scene s)
    : scene(std::move(s)),
      model(scene.tubes, scene.base),
      obstacles(geometry::loadObstacles(scene.obstacles)),
      planner(model, obstacles, scene.clearance, scene.planner) {}

std::unique_ptr<Problem> loadProblem(const std::string& path) {
  return std::make_unique<Problem>(io::loadScene(path));
}

}  // namespace cannula::planner
