// Plans a scene's target through cannula's installed libraries alone: reads
// the scene (cannula::io), loads its obstacles (cannula::geometry), plans with
// the scene's options (cannula::planner), then checks the plan on its own:
// success, the tip within the tolerance of the target recomputed from the
// returned configuration, every tube within its bounds.
//
//   plan_example SCENE
#include <cstdio>
#include <exception>

#include "cannula/core/error.h"
#include "cannula/geometry/loader.h"
#include "cannula/io/scene.h"
#include "cannula/kinematics/kinematic_model.h"
#include "cannula/planner/planner.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: plan_example SCENE\n");
    return 2;
  }
  using namespace cannula;
  try {
    const io::Scene scene = io::loadScene(argv[1]);
    const kinematics::CircularArcModel model(scene.tubes, scene.base);
    const geometry::ObstacleSet obstacles = geometry::loadObstacles(scene.obstacles);
    const planner::Planner planner(model, obstacles, scene.clearance, scene.planner);
    if (!scene.target) {
      std::fprintf(stderr, "%s: no target\n", argv[1]);
      return 2;
    }
    const planner::PlanResult plan = planner.plan(*scene.target);
    const Eigen::Vector3d tip = model.tip(plan.q);
    const double error = (tip - *scene.target).norm();
    std::printf(
        "status %s, %zu tubes, tip error %.4f (tolerance %.4f), min clearance %.4f, cost %.4f\n",
        plan.success() ? "success" : "failed", model.tubeCount(), error, scene.planner.tolerance,
        plan.min_clearance, plan.cost);
    bool ok = plan.success() && error <= scene.planner.tolerance;
    for (std::size_t i = 0; i < model.tubeCount(); ++i) {
      const double l = kinematics::length(plan.q, i);
      std::printf("tube %zu: length %.4f rotation %.4f\n", i, l, kinematics::rotation(plan.q, i));
      ok = ok && l >= model.tube(i).min_length - 1e-9 && l <= model.tube(i).max_length + 1e-9;
    }
    std::printf("%s\n", ok ? "consumer: ok" : "consumer: FAILED");
    return ok ? 0 : 1;
  } catch (const InputError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
