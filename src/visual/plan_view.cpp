#include "cannula/visual/plan_view.h"

#include <algorithm>
#include <cmath>

#include "cannula/core/error.h"
#include "cannula/visual/tube_surface.h"

namespace cannula::visual {

namespace {
void grow(geometry::Aabb& box, bool& empty, const Eigen::Vector3d& p) {
  if (!p.allFinite()) return;
  if (empty) {
    box.min = box.max = p;
    empty = false;
  } else {
    box.min = box.min.cwiseMin(p);
    box.max = box.max.cwiseMax(p);
  }
}
}  // namespace

PlanView makePlanView(const io::Scene& scene, const kinematics::KinematicModel& model,
                      const geometry::ObstacleSet& obstacles, const planner::PlanResult& plan,
                      const std::string& plan_file) {
  PlanView view{scene, model, obstacles, plan, {}, plan.target, {}, {}, {}};
  if (plan.hasAttempt()) {
    if (static_cast<std::size_t>(plan.q.size()) != model.dof())
      throwInputError(plan_file, "tubes",
                      "expected " + std::to_string(model.tubeCount()) +
                          " tubes (the scene's), got " + std::to_string(plan.q.size() / 2));
    if (!plan.q.allFinite()) throwInputError(plan_file, "tubes", "non-finite length or rotation");
    view.backbone = model.backbone(plan.q);
  }
  bool empty = true;
  grow(view.box, empty, model.base().p_WB);
  grow(view.box, empty, view.target);
  if (plan.hasAttempt()) {
    for (const auto& p : view.backbone.sample(std::max(view.backbone.totalLength() / 200.0, 1e-9)))
      grow(view.box, empty, p.p_W);
  }
  for (const auto& obstacle : obstacles.obstacles()) {
    const geometry::Aabb b = obstacle->bounds();
    if (b.min.allFinite() && b.max.allFinite()) {
      grow(view.box, empty, b.min);
      grow(view.box, empty, b.max);
    }
  }
  const double one_mm = 0.1 / scene.unit_in_cm;
  view.diameters = drawnTubeDiameters(scene.tubes, (view.box.max - view.box.min).norm(), one_mm);
  for (const auto& tube : scene.tubes)
    view.default_diameter.push_back(!(tube.outer_diameter > 0.0));
  return view;
}

}  // namespace cannula::visual
