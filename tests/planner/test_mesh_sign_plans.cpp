// End to end, through mesh files and the scene loader: a closed ball with
// zero-area and tiny slivers (file in mm, cm and m; the slivers under
// assimp's former 1e-6 square-unit cut), a ball with a hole and a ball with
// flipped triangles. A plan whose start lies inside the solid must fail
// (the backbone starts inside; through the hole too, whose cap is part of
// the obstacle), and one from outside to a target outside succeeds.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "cannula/core/error.h"
#include "cannula/evaluation/problem.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/planner/validation.h"
#include "geometry/mesh_sign_test_util.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::planner {
namespace {

using evaluation::loadProblem;
using evaluation::Problem;

using Vec3 = Eigen::Vector3d;

constexpr double kR = 10.0;  // mm, ball about the origin

struct Case {
  std::string name;
  geometry::TriangleMesh mesh_mm;
  std::string units;   // of the file
  double file_per_mm;  // file units per mm
  geometry::MeshSign sign;
};

geometry::TriangleMesh sliverBall(double area_mm2) {
  const geometry::TriangleMesh plain = test::icosphere(2, kR);
  const double edge =
      (plain.vertices[plain.triangles[0][0]] - plain.vertices[plain.triangles[0][1]]).norm();
  const double tiny = 2 * area_mm2 / edge;
  return test::sliveredSphere(2, kR, Vec3::Zero(), {0.0, 0.0, tiny, tiny, tiny});
}

std::vector<Case> cases() {
  using geometry::MeshSign;
  return {
      {"slivers in mm", sliverBall(1e-7), "mm", 1.0, MeshSign::kPseudonormal},
      {"slivers in cm", sliverBall(1e-7), "cm", 0.1, MeshSign::kPseudonormal},
      {"slivers in m", sliverBall(1e-7), "m", 0.001, MeshSign::kPseudonormal},
      {"slivers under 1e-6 mm^2", sliverBall(7.4e-7), "mm", 1.0, MeshSign::kPseudonormal},
      {"hole", test::holedSphere(2, kR, Vec3::Zero(), 0.85), "mm", 1.0, MeshSign::kWindingNumber},
      {"flipped triangles", test::flipped(test::icosphere(2, kR), 3), "mm", 1.0,
       MeshSign::kPseudonormal}};
}

// A scene in mm: three precurved tubes from `start` along +z, the ball as a
// mesh file in the case's units.
std::unique_ptr<Problem> problemFor(const Case& c, const test::TempDir& dir, const Vec3& start) {
  const std::string file = "ball-" + std::to_string(std::hash<std::string>()(c.name)) + ".obj";
  test::writeObj(dir.file(file), test::scaled(c.mesh_mm, c.file_per_mm));
  nlohmann::json scene = {
      {"name", c.name},
      {"units", "mm"},
      {"robot",
       {{"tubes",
         {{{"radius_of_curvature", 100.0}, {"max_length", 80.0}},
          {{"radius_of_curvature", 50.0}, {"max_length", 80.0}},
          {{"radius_of_curvature", 30.0}, {"max_length", 80.0}}}}}},
      {"start",
       {{"position", {start.x(), start.y(), start.z()}},
        {"direction", {0, 0, 1}},
        {"reference", {1, 0, 0}}}},
      {"obstacles", {{{"type", "mesh"}, {"file", file}, {"units", c.units}, {"name", "ball"}}}},
      {"target", {0, 0, 30}},
      {"planner", {{"seed", 3}}}};
  std::ofstream(dir.file("scene.json")) << scene.dump();
  ::testing::internal::CaptureStderr();  // the hole's warning
  auto problem = loadProblem(dir.file("scene.json"));
  ::testing::internal::GetCapturedStderr();
  return problem;
}

TEST(MeshSignPlans, StartInsideTheSolidFailsAndFromOutsideSucceeds) {
  for (const Case& c : cases()) {
    test::TempDir dir;
    {
      // Inside, aiming up the z axis: through the hole where there is one.
      const auto problem = problemFor(c, dir, Vec3(0, 0, -3));
      const auto& mesh = dynamic_cast<const geometry::MeshObstacle&>(problem->obstacles[0]);
      EXPECT_EQ(mesh.sign(), c.sign) << c.name << ": " << mesh.describe();
      EXPECT_EQ(mesh.closed(), c.sign == geometry::MeshSign::kPseudonormal) << c.name;
      EXPECT_LT(mesh.signedDistance(Vec3(0, 0, -3)), -5.0) << c.name;
      for (const Vec3& target : {Vec3(0, 0, 30), Vec3(0, 0, 4), Vec3(3, 2, 20)}) {
        const PlanResult plan = problem->planner.plan(target);
        EXPECT_EQ(plan.status, PlanStatus::kFailed) << c.name << " to " << target.transpose();
        if (plan.hasAttempt()) {
          ValidationOptions o;
          o.tolerance = problem->scene.planner.tolerance;
          const ValidationReport report =
              validate(problem->model, problem->obstacles, plan.q, target, o);
          EXPECT_FALSE(report.valid) << c.name;
        }
      }
    }
    {
      // Outside, beside the ball, to a target outside straight ahead.
      const auto problem = problemFor(c, dir, Vec3(25, 0, -20));
      const Vec3 target(25, 0, 10);
      const PlanResult plan = problem->planner.plan(target);
      EXPECT_TRUE(plan.success()) << c.name << ": " << plan.reason;
      EXPECT_GT(plan.min_clearance, 5.0) << c.name;
    }
  }
}

TEST(MeshSignPlans, SurfaceKeyMakesAMeshAnUnsignedSheet) {
  test::TempDir dir;
  test::writeObj(dir.file("cup.obj"), test::holedSphere(2, kR, Vec3::Zero(), 0.5));
  auto scene = [&](const nlohmann::json& surface) {
    nlohmann::json s = {
        {"units", "mm"},
        {"robot", {{"tubes", {{{"max_length", 80.0}}}}}},  // straight
        {"start", {{"position", {0, 0, -3}}, {"direction", {0, 0, 1}}}},
        {"obstacles", {{{"type", "mesh"}, {"file", "cup.obj"}, {"surface", surface}}}},
        {"target", {0, 0, 30}}};
    std::ofstream(dir.file("cup.json")) << s.dump();
    return dir.file("cup.json");
  };
  ::testing::internal::CaptureStderr();
  const auto solid = loadProblem(scene(false));
  const std::string warning = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(warning.find("winding number"), std::string::npos) << warning;
  EXPECT_LT(solid->obstacles[0].signedDistance(Vec3::Zero()), 0.0);
  ::testing::internal::CaptureStderr();
  const auto sheet = loadProblem(scene(true));
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  const auto& mesh = dynamic_cast<const geometry::MeshObstacle&>(sheet->obstacles[0]);
  EXPECT_EQ(mesh.sign(), geometry::MeshSign::kUnsigned);
  EXPECT_GT(mesh.signedDistance(Vec3::Zero()), 0.5 * kR);
  // Out of the open cup along its axis: clear of a sheet, not of a solid.
  EXPECT_TRUE(sheet->planner.plan(Vec3(0, 0, 30)).success());
  EXPECT_FALSE(solid->planner.plan(Vec3(0, 0, 30)).success());
  try {
    loadProblem(scene("yes"));
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("obstacles[0].surface"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cannula::planner
