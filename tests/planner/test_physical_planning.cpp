// Planning with the bending model (CONTRACT section 6) through the same
// engine: every success rechecked independently of the planner (the plan's
// base values replayed, the contract's feasibility rules in beta, the
// clearance of the spheres by dense sampling against their formula), the
// translation bounds enforced by every method, and the other obstacle types.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cannula/evaluation/problem.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/sphere_mesh.h"
#include "cannula/geometry/stl_writer.h"
#include "cannula/io/plan_io.h"
#include "cannula/kinematics/bending_model.h"
#include "cannula/kinematics/cosserat_model.h"
#include "cannula/planner/validation.h"
#include "test_util.h"

namespace cannula::planner {
namespace {

using evaluation::loadProblem;
using evaluation::Problem;
using nlohmann::json;

const std::string kScene = std::string(CANNULA_ASSETS_DIR) + "/example/nitinol-bending.json";

json sceneJson() {
  std::ifstream in(kScene);
  return json::parse(in);
}

std::unique_ptr<Problem> problemOf(const json& j, const test::TempDir& dir) {
  return loadProblem(dir.write("scene.json", j.dump()));
}

// The contract's rules on the plan's base values, and its tip replayed
// from them.
const kinematics::PhysicalTubeSet& physicalTubes(const kinematics::KinematicModel& model) {
  if (const auto* c = dynamic_cast<const kinematics::CosseratModel*>(&model)) return c->tubes();
  return dynamic_cast<const kinematics::BendingModel&>(model).tubes();
}

void expectFeasibleInBeta(const Problem& p, const PlanResult& plan) {
  const kinematics::PhysicalTubeSet& set = physicalTubes(p.model);
  const std::size_t n = p.model.tubeCount();
  ASSERT_EQ(plan.translations.size(), n);
  std::vector<double> alpha(n);
  for (std::size_t i = 0; i < n; ++i) {
    const kinematics::PhysicalTube& t = set.physical(i);
    const double beta = plan.translations[i], tip = beta + t.length;
    const double eps = 1e-9 * t.length;
    EXPECT_LE(beta, eps) << i;
    EXPECT_GE(beta, t.translation_min - eps) << i;
    EXPECT_LE(beta, t.translation_max + eps) << i;
    EXPECT_GE(tip, -eps) << i;
    if (i > 0) {
      EXPECT_LE(beta, plan.translations[i - 1] + eps) << i;
      EXPECT_GE(tip, plan.translations[i - 1] + set.physical(i - 1).length - eps) << i;
    }
    alpha[i] = kinematics::rotation(plan.q, i);
  }
  const kinematics::Configuration q = set.fromBaseValues(plan.translations, alpha);
  EXPECT_LT((p.model.tip(q) - plan.tip).norm(), 1e-9);
  EXPECT_LE((plan.tip - plan.target).norm(), p.scene.planner.tolerance);
}

// Every sphere cleared by each backbone point, sampled every 1e-3 scene
// units, by more than the outer radius of the tube there.
void expectSpheresCleared(const Problem& p, const PlanResult& plan) {
  const kinematics::Backbone b = p.model.backbone(plan.q);
  for (const auto& arc : b.arcs()) {
    const double r = 0.5 * p.model.tube(arc.tube).outer_diameter + p.scene.clearance;
    const int n = std::max(1, static_cast<int>(std::ceil(arc.length / 1e-3)));
    for (int k = 0; k <= n; ++k) {
      const Eigen::Vector3d x = arc.point(arc.length * k / n);
      for (const auto& o : p.obstacles.obstacles()) {
        const auto* s = dynamic_cast<const geometry::Sphere*>(o.get());
        ASSERT_NE(s, nullptr);
        EXPECT_GT((x - s->center()).norm() - s->radius(), r) << o->name();
      }
    }
  }
}

TEST(PhysicalPlanning, SqpPlansTheNitinolExampleWithValidPlans) {
  const test::TempDir dir;
  const auto p = problemOf(sceneJson(), dir);
  EXPECT_STREQ(p->model.name(), "bending");
  int successes = 0;
  for (const Eigen::Vector3d& target : io::batchTargets(p->scene)) {
    const PlanResult plan = p->planner.plan(target);
    ASSERT_TRUE(plan.hasAttempt());
    if (!plan.success()) continue;
    ++successes;
    expectFeasibleInBeta(*p, plan);
    expectSpheresCleared(*p, plan);
    // The plan file carries the model and each tube's translation and reads back.
    EXPECT_EQ(plan.model, "bending");
    const std::string file = dir.write("plan.json", io::planToJson(plan, kScene));
    const PlanResult back = io::loadPlan(file);
    EXPECT_EQ(back.model, "bending");
    ASSERT_EQ(back.translations.size(), plan.translations.size());
    for (std::size_t i = 0; i < plan.translations.size(); ++i)
      EXPECT_DOUBLE_EQ(back.translations[i], plan.translations[i]);
  }
  // Measured: all 4 (a planner that lost them would be a regression).
  EXPECT_GE(successes, 3);
}

TEST(PhysicalPlanning, TranslationBoundsHoldInEveryMethod) {
  // Tube 2's base at most 24 behind the entry, tube 3's at least 40:
  // constraints on running sums of q, not boxes.
  json j = sceneJson();
  j["robot"]["tubes"][1]["translation_min"] = -24.0;
  j["robot"]["tubes"][2]["translation_max"] = -40.0;
  for (const char* method : {"sqp", "paper"}) {
    j["planner"]["method"] = method;
    const test::TempDir dir;
    const auto p = problemOf(j, dir);
    ASSERT_EQ(p->model.constraintMatrix().rows(), 2);
    for (const Eigen::Vector3d& target : io::batchTargets(p->scene)) {
      const PlanResult plan = p->planner.plan(target);
      ASSERT_TRUE(plan.hasAttempt());
      // Every attempt, valid or not, within the bounds.
      EXPECT_EQ(p->model.violatedConstraint(plan.q), -1) << method;
      EXPECT_GE(plan.translations[1], -24.0 - 1e-9) << method;
      EXPECT_LE(plan.translations[2], -40.0 + 1e-9) << method;
      if (plan.success()) expectFeasibleInBeta(*p, plan);
    }
  }
}

TEST(PhysicalPlanning, ValidationRefusesAConfigurationOutsideTheTranslationBounds) {
  json j = sceneJson();
  j["robot"]["tubes"][1]["translation_min"] = -24.0;
  j["obstacles"] = json::array();
  const test::TempDir dir;
  const auto p = problemOf(j, dir);
  kinematics::Configuration q(6);
  q << 10.0, 0.0, 5.0, 0.0, 2.0, 0.0;  // beta_2 = 15 - 40 = -25 < -24
  ValidationOptions o;
  o.tolerance = 1e9;
  const ValidationReport r = validate(p->model, p->obstacles, q, Eigen::Vector3d::Zero(), o);
  EXPECT_FALSE(r.valid);
  EXPECT_FALSE(r.lengths_ok);
  EXPECT_NE(r.reason.find("translation"), std::string::npos) << r.reason;
  q[2] = 6.0;  // beta_2 = -24
  EXPECT_TRUE(validate(p->model, p->obstacles, q, Eigen::Vector3d::Zero(), o).valid);
}

TEST(PhysicalPlanning, MeshAndTetmeshObstaclesServeTheBendingModel) {
  // The example's vessel as a triangle mesh and as a Gmsh tetrahedral mesh
  // of the unit sphere scaled into place: the same engine plans around them
  // and every success is valid against the file obstacle itself.
  const test::TempDir dir;
  std::ofstream(dir.file("vessel.stl"), std::ios::binary)
      << geometry::binaryStl(geometry::sphereMesh({10.0, 10.5, 6.0}, 1.6, 24), "vessel");
  json j = sceneJson();
  j["obstacles"] =
      json::array({{{"type", "mesh"}, {"file", "vessel.stl"}, {"units", "cm"}, {"name", "vessel"}},
                   {{"type", "tetmesh"},
                    {"file", std::string(CANNULA_TEST_DATA_DIR) + "/tetmesh/gmsh_sphere_41.msh"},
                    {"units", "cm"},
                    {"transform", {{2, 0, 0, 13.5}, {0, 2, 0, 8}, {0, 0, 2, 9}, {0, 0, 0, 1}}},
                    {"name", "nerve"}}});
  j["targets"] = json::array({{11.0, 9.0, 14.0}, {12.0, 11.5, 9.5}});
  const auto p = problemOf(j, dir);
  int successes = 0;
  for (const Eigen::Vector3d& target : io::batchTargets(p->scene)) {
    const PlanResult plan = p->planner.plan(target);
    if (!plan.success()) continue;
    ++successes;
    expectFeasibleInBeta(*p, plan);
    ValidationOptions o;
    o.tolerance = p->scene.planner.tolerance;
    o.clearance = p->scene.clearance;
    EXPECT_TRUE(validate(p->model, p->obstacles, plan.q, target, o).valid);
    EXPECT_GT(plan.min_clearance, 0.0);
  }
  EXPECT_GE(successes, 1);
}

}  // namespace
}  // namespace cannula::planner

namespace cannula::planner {
namespace {

// A cosserat robot that does not snap in its workspace (mild inner
// curvatures), with one sphere off the way.
json gentleCosserat() {
  json j = sceneJson();
  j["robot"] = json::parse(R"({"model": "cosserat", "tubes": [
    {"name": "outer", "length": 20, "curved_length": 20, "radius_of_curvature": 10,
     "outer_diameter": 0.239, "inner_diameter": 0.201, "youngs_modulus": 6e10},
    {"name": "middle", "length": 30, "curved_length": 10, "radius_of_curvature": 20,
     "outer_diameter": 0.16, "inner_diameter": 0.127, "youngs_modulus": 6e10},
    {"name": "inner", "length": 40, "curved_length": 10, "radius_of_curvature": 30,
     "outer_diameter": 0.086, "inner_diameter": 0.058, "youngs_modulus": 6e10}]})");
  j["obstacles"] = json::array(
      {{{"type", "sphere"}, {"center", {4.0, 10.0, 8.0}}, {"radius", 1.5}, {"name", "off"}}});
  j["planner"]["restarts"] = 4;
  j["planner"]["max_restarts"] = 8;
  j["planner"]["global_samples"] = 2000;  // each sample is a shooting solve
  return j;
}

TEST(CosseratPlanning, PlansAReachableTargetWithAStableValidPlan) {
  const test::TempDir dir;
  json j = gentleCosserat();
  // The target: the tip of a configuration the model itself calls stable.
  {
    const auto p = problemOf(j, dir);
    kinematics::Configuration q(6);
    q << 12.0, 0.5, 6.0, 2.0, 4.0, 1.0;
    ASSERT_EQ(p->model.stable(q), std::optional<bool>(true));
    const Eigen::Vector3d tip = p->model.tip(q);
    j["target"] = {tip.x(), tip.y(), tip.z()};
    j.erase("targets");
  }
  const auto p = problemOf(j, dir);
  EXPECT_STREQ(p->model.name(), "cosserat");
  const PlanResult plan = p->planner.plan(*p->scene.target);
  ASSERT_TRUE(plan.success()) << plan.reason;
  ASSERT_TRUE(plan.stable.has_value());
  EXPECT_TRUE(*plan.stable);
  expectFeasibleInBeta(*p, plan);
  // Validity rechecked, stability required.
  ValidationOptions o;
  o.tolerance = p->scene.planner.tolerance;
  EXPECT_TRUE(validate(p->model, p->obstacles, plan.q, plan.target, o).valid);
  const std::string text = io::planToJson(plan, "s.json");
  EXPECT_NE(text.find("\"stable\":true"), std::string::npos) << text;
}

TEST(CosseratPlanning, AnUnstableConfigurationIsNoSuccessUnlessAllowed) {
  // The nitinol set of the example: its inner tubes are curved enough to
  // snap over their long transmissions.
  json j = sceneJson();
  j["robot"]["model"] = "cosserat";
  j["obstacles"] = json::array();
  j["planner"]["method"] = "paper";  // no global stage to build
  const test::TempDir dir;
  const auto p = problemOf(j, dir);
  kinematics::Configuration q(6);
  q << 8.0, 0.3, 12.0, 2.0, 6.0, 4.1;
  ASSERT_EQ(p->model.stable(q), std::optional<bool>(false));
  const Eigen::Vector3d tip = p->model.tip(q);
  ValidationOptions o;
  const ValidationReport refused = validate(p->model, p->obstacles, q, tip, o);
  EXPECT_FALSE(refused.valid);
  EXPECT_NE(refused.reason.find("unstable"), std::string::npos) << refused.reason;
  o.require_stable = false;
  const ValidationReport allowed = validate(p->model, p->obstacles, q, tip, o);
  EXPECT_TRUE(allowed.valid) << allowed.reason;
  EXPECT_EQ(allowed.stable, std::optional<bool>(false));
}

}  // namespace
}  // namespace cannula::planner
