// The 3D page's pieces without a browser: vertex-clustering decimation and
// the page's data (Chromium's view of it: tests/apps/test_cli_view.cpp).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "cannula/core/error.h"
#include "cannula/evaluation/problem.h"
#include "cannula/geometry/sphere_mesh.h"
#include "cannula/visual/plan_page.h"
#include "visual/page_data.h"

namespace cannula::visual {
namespace {

using cannula::test::pageData;

TEST(DecimateMesh, FitsTheBudgetAndStaysOnTheSurface) {
  const geometry::TriangleMesh sphere = geometry::sphereMesh({1, 2, 3}, 2.0, 60);
  ASSERT_GT(sphere.triangles.size(), 10000u);
  for (std::size_t budget : {5000u, 1000u, 200u}) {
    double cell = 0.0;
    const geometry::TriangleMesh d = decimateMesh(sphere, budget, &cell);
    EXPECT_LE(d.triangles.size(), budget);
    // The finest grid that fits: not far below the budget.
    EXPECT_GT(d.triangles.size(), budget / 4) << budget;
    EXPECT_GT(cell, 0.0);
    // A cell's vertices merge at their mean: within a cell's diagonal of
    // the sphere, and every index in range.
    for (const Eigen::Vector3d& v : d.vertices)
      EXPECT_NEAR((v - Eigen::Vector3d(1, 2, 3)).norm(), 2.0, std::sqrt(3.0) * cell) << budget;
    for (const auto& t : d.triangles)
      for (int k = 0; k < 3; ++k) {
        EXPECT_GE(t[k], 0);
        EXPECT_LT(t[k], static_cast<int>(d.vertices.size()));
      }
  }
  // Within the budget: the mesh itself, cell 0.
  double cell = 1.0;
  const geometry::TriangleMesh same = decimateMesh(sphere, sphere.triangles.size(), &cell);
  EXPECT_EQ(same.triangles, sphere.triangles);
  EXPECT_EQ(cell, 0.0);
}

TEST(PlanPage, HoldsTheLibraryOnceAndThePlansData) {
  const auto problem =
      evaluation::loadProblem(std::string(CANNULA_ASSETS_DIR) + "/example/example.json");
  planner::PlanResult plan;
  plan.q.resize(6);
  plan.q << 7.089, 4.61, 6.374, 1.758, 3.995, 0.415;
  plan.target = Eigen::Vector3d(11, 9, 14);
  // Stand-ins for the library whose text would end a <script> early.
  const ThreeJs js{"var THREE = {}; // </script> @DATA@", "/* OrbitControls </SCRIPT> */"};
  const PlanView view =
      makePlanView(problem->scene, problem->model, problem->obstacles, plan, "p.json");
  PageSummary summary;
  const std::string page = renderPlanPage(view, "p.json", js, {}, &summary);
  EXPECT_NE(page.find("var THREE = {}; // <\\/script> @DATA@"), std::string::npos);
  EXPECT_EQ(page.find("@THREE@"), std::string::npos);
  EXPECT_EQ(page.find("@ORBIT@"), std::string::npos);
  const nlohmann::json data = pageData(page);
  EXPECT_EQ(data["tubes"].size(), 3u);
  EXPECT_EQ(data["obstacles"].size(), problem->obstacles.size());
  EXPECT_GE(data["backbone"].size(), 2u);
  EXPECT_EQ(data["units"], "cm");
  EXPECT_EQ(data["obstacles"][0]["name"], problem->obstacles.obstacles()[0]->name());
  EXPECT_GT(summary.triangles, 0u);

  // A failed plan that made no attempt: the scene alone, not an error.
  planner::PlanResult none;
  none.target = plan.target;
  const PlanView empty =
      makePlanView(problem->scene, problem->model, problem->obstacles, none, "p.json");
  const nlohmann::json scene_only = pageData(renderPlanPage(empty, "p.json", js));
  EXPECT_TRUE(scene_only["tubes"].empty());
  EXPECT_TRUE(scene_only["backbone"].empty());
  EXPECT_EQ(scene_only["obstacles"].size(), problem->obstacles.size());
}

TEST(PlanPage, MissingLibraryIsBadInputNamingTheFile) {
  try {
    loadThreeJs("/nonexistent/three");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/three/three.min.js"), std::string::npos);
  }
}

}  // namespace
}  // namespace cannula::visual
