// End to end: the example scene with its six spheres replaced by one OctoMap
// occupancy grid (file in m, scene in cm) plans every target, and every plan
// is also valid against the original spheres. Planned with the "sqp" method:
// the paper's method passes too but takes minutes (millions of distance
// queries, each a search of the octree).
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "cannula/evaluation/problem.h"
#include "cannula/geometry/sphere.h"
#include "cannula/planner/validation.h"
#include "octree_test_util.h"
#include "test_util.h"

namespace cannula::planner {
namespace {

using evaluation::loadProblem;
using evaluation::Problem;

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

// 0.5 mm cells: at 1 mm the grid stands up to 1.7 mm beyond the spheres and
// the paper's method no longer finds a plan for every target.
constexpr double kResolutionM = 0.0005;

TEST(OctreeScenes, ExampleWithVoxelisedSpheresPlansEveryTargetValidAgainstTheSpheres) {
  test::TempDir dir;
  auto scene = nlohmann::json::parse(test::readText(kExample));
  ASSERT_EQ(scene["units"], "cm");
  scene["planner"]["method"] = "sqp";
  std::vector<test::Ball> balls_m;
  std::vector<std::shared_ptr<const geometry::Obstacle>> spheres;
  for (const auto& o : scene["obstacles"]) {
    ASSERT_EQ(o["type"], "sphere");
    const Eigen::Vector3d c(o["center"][0].get<double>(), o["center"][1].get<double>(),
                            o["center"][2].get<double>());
    const double r = o["radius"].get<double>();
    balls_m.push_back({c / 100.0, r / 100.0});
    spheres.push_back(std::make_shared<geometry::Sphere>(c, r));
  }
  // Every voxel a ball touches is occupied, so the grid contains each sphere
  // and clearing the grid clears the spheres (the grid stands up to a voxel
  // diagonal, sqrt(3) kResolutionM, beyond them).
  octomap::OcTree tree(kResolutionM);
  test::fill(tree, test::voxelise(tree, balls_m, test::Voxelise::kTouching).occupied);
  ASSERT_TRUE(tree.writeBinary(dir.file("anatomy.bt")));
  scene["obstacles"] = nlohmann::json::array(
      {{{"type", "octomap"}, {"file", "anatomy.bt"}, {"units", "m"}, {"name", "anatomy"}}});
  std::ofstream(dir.file("octree.json")) << scene.dump();

  const auto problem = loadProblem(dir.file("octree.json"));
  ASSERT_EQ(problem->obstacles.size(), 1u);
  EXPECT_EQ(problem->obstacles[0].type(), "octomap");
  const geometry::ObstacleSet original(spheres);
  ASSERT_EQ(problem->scene.targets.size(), 4u);
  for (const Eigen::Vector3d& target : problem->scene.targets) {
    const PlanResult plan = problem->planner.plan(target);
    EXPECT_TRUE(plan.success()) << target.transpose() << ": " << plan.reason;
    if (!plan.success()) continue;
    ValidationOptions o;
    o.tolerance = problem->scene.planner.tolerance;
    o.clearance = problem->scene.clearance;
    o.spacing = 0.05;
    const ValidationReport against_grid =
        validate(problem->model, problem->obstacles, plan.q, target, o);
    EXPECT_TRUE(against_grid.valid) << against_grid.reason;
    const ValidationReport against_spheres = validate(problem->model, original, plan.q, target, o);
    EXPECT_TRUE(against_spheres.valid) << target.transpose() << ": " << against_spheres.reason;
    // The grid contains the spheres: it never leaves more room than they do.
    EXPECT_LE(against_grid.min_clearance, against_spheres.min_clearance + 1e-3);
  }
}

}  // namespace
}  // namespace cannula::planner
