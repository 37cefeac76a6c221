// Lumens (`"free_inside": true`): the complement obstacle's algebra, the
// loader's rules (an open surface needs "cap", the entry must be inside),
// and plans through a forked, bent synthetic lumen whose every success is
// checked against the lumen's own implicit function, not the mesh.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cannula/core/error.h"
#include "cannula/evaluation/problem.h"
#include "cannula/geometry/complement_obstacle.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/sphere.h"
#include "cannula/kinematics/kinematic_model.h"
#include "cannula/planner/validation.h"
#include "geometry/lumen_test_util.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::planner {
namespace {

using Vec3 = Eigen::Vector3d;

TEST(Lumen, ComplementNegatesDistanceAndGradientAndHasNoBoundingBox) {
  auto ball = std::make_shared<geometry::Sphere>(Vec3(1, 2, 3), 4.0);
  const geometry::ComplementObstacle lumen(ball);
  EXPECT_FALSE(lumen.boundedByBox());
  EXPECT_TRUE(ball->boundedByBox());
  EXPECT_EQ(lumen.kind(), geometry::ObstacleKind::kSphere);
  for (const Vec3& p : {Vec3(1, 2, 3.5), Vec3(9, 2, 3), Vec3(1, -1, 3), Vec3(40, 0, 0)}) {
    EXPECT_DOUBLE_EQ(lumen.signedDistance(p), -ball->signedDistance(p));
    const geometry::DistanceResult a = lumen.distance(p), b = ball->distance(p);
    EXPECT_DOUBLE_EQ(a.distance, -b.distance);
    EXPECT_EQ(a.nearest_W, b.nearest_W);
    EXPECT_EQ(a.gradient_W, -b.gradient_W);
    // A bound below the distance may not cut a far point's answer short:
    // far outside the ball is deep inside the lumen's obstacle.
    EXPECT_DOUBLE_EQ(lumen.distance(p, geometry::DistanceRequest::bounded(0.5)).distance,
                     -ball->signedDistance(p));
  }
  EXPECT_THROW(geometry::ComplementObstacle(nullptr), std::invalid_argument);
}

// Validation takes no bound from a lumen's box: the part of the backbone
// outside the box is deep inside the obstacle, and the reported minimum
// clearance is that of the whole backbone.
TEST(Lumen, ValidationMeasuresTheBackboneOutsideTheLumensBox) {
  kinematics::Tube outer, inner;
  outer.max_length = inner.max_length = 10.0;
  const kinematics::CircularArcModel model(
      {outer, inner}, kinematics::BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  const geometry::ObstacleSet lumen({std::make_shared<geometry::ComplementObstacle>(
      std::make_shared<geometry::Sphere>(Vec3(0, 0, 1), 1.5))});
  Eigen::VectorXd q(4);
  q << 4.0, 0.0, 6.0, 0.0;  // to z = 10; the second arc lies wholly outside the box
  ASSERT_LT((model.tip(q) - Vec3(0, 0, 10)).norm(), 1e-12);
  ValidationOptions o;
  o.tolerance = 0.3;
  o.spacing = 0.5;
  const ValidationReport report = validate(model, lumen, q, Vec3(0, 0, 10), o);
  EXPECT_FALSE(report.valid);
  EXPECT_NEAR(report.min_clearance, -7.5, 1e-6);  // at the tip, 9 from the centre
}

struct LumenFiles {
  test::TempDir dir;
  test::ForkedLumen lumen;
  geometry::TriangleMesh closed = test::forkedLumenMesh(lumen);
  geometry::TriangleMesh open = test::withoutEnds(closed, lumen);
  LumenFiles() {
    test::writeObj(dir.file("closed.obj"), closed);
    test::writeObj(dir.file("open.obj"), open);
  }
};

LumenFiles& files() {
  static LumenFiles* f = new LumenFiles();
  return *f;
}

nlohmann::json scene(const std::string& file, bool cap, const Vec3& start) {
  nlohmann::json lumen = {
      {"type", "mesh"}, {"file", file}, {"free_inside", true}, {"name", "fork"}};
  if (cap) lumen["cap"] = true;
  return {{"name", "forked lumen"},
          {"units", "mm"},
          {"robot",
           {{"tubes",
             {{{"name", "outer"}, {"max_length", 40.0}, {"outer_diameter", 1.2}},
              {{"name", "middle"},
               {"radius_of_curvature", 50.0},
               {"max_length", 60.0},
               {"outer_diameter", 1.0}},
              {{"name", "inner"},
               {"radius_of_curvature", 40.0},
               {"max_length", 60.0},
               {"outer_diameter", 0.8}}}}}},
          {"start",
           {{"position", {start.x(), start.y(), start.z()}},
            {"direction", {0, 0, 1}},
            {"reference", {1, 0, 0}}}},
          {"clearance", 0.3},
          {"obstacles", {lumen}},
          {"target", {0, 0, 10}},
          {"planner", {{"seed", 11}, {"tolerance", 0.5}, {"spacing", 1.0}}}};
}

std::string writeScene(const nlohmann::json& j, const std::string& name) {
  const std::string path = files().dir.file(name);
  std::ofstream(path) << j.dump();
  return path;
}

TEST(Lumen, TheTestLumenIsClosedWhenWholeAndOpenAtThreeEndsWhenCut) {
  const geometry::MeshObstacle whole(files().closed);
  EXPECT_TRUE(whole.closed()) << whole.describe();
  const geometry::MeshObstacle cut(files().open);
  EXPECT_FALSE(cut.closed());
  EXPECT_EQ(cut.topology().holes, 3u) << cut.describe();  // capped for the winding number
  geometry::MeshObstacleOptions cap;
  cap.cap_holes = true;
  const geometry::MeshObstacle capped(files().open, cap);
  EXPECT_TRUE(capped.closed()) << capped.describe();
  EXPECT_EQ(capped.sign(), geometry::MeshSign::kPseudonormal);
  EXPECT_EQ(capped.topology().holes, 3u);
  EXPECT_NE(capped.describe().find("after capping 3 boundary loops"), std::string::npos);
}

TEST(Lumen, AnOpenSurfaceNeedsCapAndTheEntryMustBeInside) {
  const Vec3 inside(0, 0, -10), outside(0, 0, -30);
  try {
    evaluation::loadProblem(writeScene(scene("open.obj", false, inside), "open.json"));
    ADD_FAILURE() << "an open lumen without cap was accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("open.json"), std::string::npos) << what;
    EXPECT_NE(what.find("obstacles[0].free_inside"), std::string::npos) << what;
    EXPECT_NE(what.find("\"cap\": true"), std::string::npos) << what;
  }
  try {
    evaluation::loadProblem(writeScene(scene("closed.obj", false, outside), "outside.json"));
    ADD_FAILURE() << "an entry outside the lumen was accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("start.position"), std::string::npos) << what;
    EXPECT_NE(what.find("not inside the lumen"), std::string::npos) << what;
  }
  // "cap" without free_inside is refused by the scene loader.
  nlohmann::json j = scene("open.obj", true, inside);
  j["obstacles"][0].erase("free_inside");
  EXPECT_THROW(evaluation::loadProblem(writeScene(j, "cap.json")), InputError);
}

// Targets along both branches (and one outside the lumen, which must fail):
// every success keeps every backbone point inside the lumen's implicit
// surface by the tube's radius (less the mesh's 0.1 mm of facetting), and
// some succeed in each branch.
TEST(Lumen, PlansStayInsideTheForkedLumen) {
  const test::ForkedLumen& lumen = files().lumen;
  for (const bool cap : {false, true}) {
    const std::string file = cap ? "open.obj" : "closed.obj";
    auto problem = evaluation::loadProblem(
        writeScene(scene(file, cap, Vec3(0, 0, -10)), cap ? "capped.json" : "whole.json"));
    ASSERT_FALSE(problem->obstacles[0].boundedByBox());
    struct Goal {
      Vec3 target;
      char branch;
    };
    std::vector<Goal> goals;
    for (double deg : {10.0, 20.0, 30.0, 40.0}) {
      goals.push_back({test::ForkedLumen::branchA(deg * M_PI / 180), 'A'});
      goals.push_back({test::ForkedLumen::branchB(deg * M_PI / 180), 'B'});
    }
    goals.push_back({Vec3(0, 0, 5), 'T'});
    int successes_a = 0, successes_b = 0;
    for (const Goal& g : goals) {
      const PlanResult plan = problem->planner.plan(g.target);
      if (!plan.success()) continue;
      successes_a += g.branch == 'A';
      successes_b += g.branch == 'B';
      const kinematics::Backbone backbone = problem->model.backbone(plan.q);
      EXPECT_LE((backbone.tip() - g.target).norm(), 0.5 + 1e-9);
      for (const kinematics::BackbonePoint& b : backbone.sample(0.1)) {
        const double radius = 0.5 * problem->model.tube(backbone.arcs()[b.arc].tube).outer_diameter;
        EXPECT_LT(lumen.implicit(b.p_W), -(radius + 0.3) + 0.1)
            << (cap ? "capped" : "whole") << ", target " << g.target.transpose() << ", point "
            << b.p_W.transpose();
      }
    }
    std::printf("%s lumen: branch A %d/4, branch B %d/4 planned\n", cap ? "capped" : "whole",
                successes_a, successes_b);
    EXPECT_GE(successes_a, 2) << (cap ? "capped" : "whole");
    EXPECT_GE(successes_b, 2) << (cap ? "capped" : "whole");
    // Outside the lumen (beside the trunk): no plan.
    EXPECT_FALSE(problem->planner.plan(Vec3(12, 0, 5)).success());
  }
}

}  // namespace
}  // namespace cannula::planner
