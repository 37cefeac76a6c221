// Every number that is not finite is a failure, never a pass: distances an
// obstacle answers as NaN or infinity, configurations, targets and
// transforms that overflow. Each of these once passed as clear (std::min
// keeps the other operand of a NaN, and every comparison with NaN is false).
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>

#include "cannula/core/error.h"
#include "cannula/geometry/octree_obstacle.h"
#include "cannula/geometry/sphere.h"
#include "cannula/io/scene.h"
#include "cannula/planner/planner.h"
#include "cannula/planner/validation.h"
#include "octree_test_util.h"
#include "test_util.h"

namespace cannula::planner {
namespace {

using geometry::ObstacleSet;
using kinematics::BasePose;
using kinematics::CircularArcModel;
using kinematics::Tube;

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

// A sphere whose distance is `poison` wherever z exceeds `above`, as an
// obstacle with an overflowing transform or a corrupt file answers.
class Poisoned final : public geometry::Obstacle {
 public:
  Poisoned(double poison, double above)
      : sphere_(Eigen::Vector3d(3, 0, 2), 1.0), poison_(poison), above_(above) {
    setName("poisoned");
  }
  double signedDistance(const Eigen::Vector3d& p) const override {
    return p.z() > above_ ? poison_ : sphere_.signedDistance(p);
  }
  geometry::Aabb bounds() const override {
    return {Eigen::Vector3d::Constant(-10), Eigen::Vector3d::Constant(10)};
  }
  geometry::ObstacleKind kind() const override { return geometry::ObstacleKind::kOther; }

 private:
  geometry::Sphere sphere_;
  double poison_, above_;
};

// NaN everywhere, with bounds that are NaN too (no box can clear it).
class Undefined final : public geometry::Obstacle {
 public:
  Undefined() { setName("undefined"); }
  double signedDistance(const Eigen::Vector3d&) const override { return kNaN; }
  geometry::Aabb bounds() const override {
    return {Eigen::Vector3d::Constant(kNaN), Eigen::Vector3d::Constant(kNaN)};
  }
  geometry::ObstacleKind kind() const override { return geometry::ObstacleKind::kOther; }
};

CircularArcModel straightModel() {
  Tube t;
  t.max_length = 10.0;
  return CircularArcModel({t}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
}

Eigen::VectorXd q1(double l) {
  Eigen::VectorXd q(2);
  q << l, 0.0;
  return q;
}

ValidationOptions opts(bool certify_only) {
  ValidationOptions o;
  o.tolerance = 0.3;
  o.spacing = 0.5;
  o.certify_only = certify_only;
  return o;
}

void expectNonFiniteFailure(const ValidationReport& r, const std::string& fragment) {
  EXPECT_FALSE(r.valid);
  EXPECT_FALSE(r.clearance_ok);
  EXPECT_NE(r.reason.find(fragment), std::string::npos) << r.reason;
  EXPECT_EQ(r.min_clearance, -kInf);
}

TEST(NonFinite, DistancesThatAreNotFiniteFailValidation) {
  const auto model = straightModel();
  for (double poison : {kNaN, kInf, -kInf})
    for (bool certify : {false, true}) {
      // Clear of the sphere along the whole tube; only the upper half's
      // distances are poisoned.
      ObstacleSet obstacles({std::make_shared<Poisoned>(poison, 2.5)});
      const ValidationReport r = validate(model, obstacles, q1(5.0), {0, 0, 5}, opts(certify));
      expectNonFiniteFailure(r, "distance to obstacle 'poisoned' is not a finite number");
      EXPECT_TRUE(r.tip_ok);  // the plan is otherwise fine
      EXPECT_EQ(r.closest_obstacle, "poisoned");
      // The same tube below the poisoned region is valid: only what was asked counts.
      ObstacleSet low({std::make_shared<Poisoned>(poison, 7.0)});
      EXPECT_TRUE(validate(model, low, q1(5.0), {0, 0, 5}, opts(certify)).valid);
    }
  ObstacleSet undefined({std::make_shared<Undefined>()});
  for (bool certify : {false, true})
    expectNonFiniteFailure(validate(model, undefined, q1(5.0), {0, 0, 5}, opts(certify)),
                           "distance to obstacle 'undefined' is not a finite number");
}

TEST(NonFinite, ANonFiniteObstacleAmongFiniteOnesStillFails) {
  const auto model = straightModel();
  auto near = std::make_shared<geometry::Sphere>(Eigen::Vector3d(1.5, 0, 2), 0.5);
  near->setName("near");
  ObstacleSet obstacles({near, std::make_shared<Undefined>()});
  const ValidationReport r = validate(model, obstacles, q1(5.0), {0, 0, 5}, opts(false));
  expectNonFiniteFailure(r, "'undefined' is not a finite number");
}

TEST(NonFinite, ConfigurationTargetOrRequirementThatIsNotFiniteFails) {
  const auto model = straightModel();
  ObstacleSet none;
  ObstacleSet sphere({std::make_shared<geometry::Sphere>(Eigen::Vector3d(3, 0, 2), 1.0)});
  for (const ObstacleSet* obstacles : {&none, &sphere}) {
    for (double bad : {kNaN, kInf}) {
      Eigen::VectorXd q = q1(5.0);
      q[1] = bad;  // the rotation
      expectNonFiniteFailure(validate(model, *obstacles, q, {0, 0, 5}, opts(false)),
                             "configuration");
      q = q1(bad);  // the length
      expectNonFiniteFailure(validate(model, *obstacles, q, {0, 0, 5}, opts(true)),
                             "configuration");
      expectNonFiniteFailure(validate(model, *obstacles, q1(5.0), {0, bad, 5}, opts(false)),
                             "target");
      ValidationOptions o = opts(false);
      o.clearance = bad;
      expectNonFiniteFailure(validate(model, *obstacles, q1(5.0), {0, 0, 5}, o),
                             "not a finite number");
    }
    // A tip 1e308 away from the target: its distance overflows.
    expectNonFiniteFailure(validate(model, *obstacles, q1(5.0), {1.5e308, 1.5e308, 0}, opts(false)),
                           "not a finite number");
  }
  // A tube diameter that overflows the requirement.
  Tube t;
  t.max_length = 10.0;
  t.outer_diameter = std::numeric_limits<double>::max();
  const CircularArcModel fat({t}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  ValidationOptions o = opts(false);
  o.clearance = std::numeric_limits<double>::max();
  expectNonFiniteFailure(validate(fat, sphere, q1(5.0), {0, 0, 5}, o), "not a finite number");
}

TEST(NonFinite, AnInfiniteLengthIsSampledWithoutOverflow) {
  // ceil(inf / spacing) was cast to a size: undefined, in practice a huge
  // vector or none.
  const auto model = straightModel();
  const kinematics::Backbone backbone = model.backbone(q1(kInf));
  const std::vector<kinematics::BackbonePoint> points = backbone.sample(0.5);
  EXPECT_EQ(points.size(), 2u);
  EXPECT_FALSE(points.back().p_W.allFinite());
  expectNonFiniteFailure(validate(model, ObstacleSet(), q1(kInf), {0, 0, 5}, opts(false)),
                         "configuration");
}

TEST(NonFinite, WithoutObstaclesTheClearanceStaysInfiniteAndThePlanValid) {
  const auto model = straightModel();
  const ValidationReport r = validate(model, ObstacleSet(), q1(5.0), {0, 0, 5}, opts(false));
  EXPECT_TRUE(r.valid) << r.reason;
  EXPECT_EQ(r.min_clearance, kInf);
}

TEST(NonFinite, PlannerNeverSucceedsAgainstAnObstacleAnsweringNaN) {
  Tube t;
  t.curvature = 0.1;
  t.max_length = 20.0;
  const CircularArcModel model({t}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  const Eigen::Vector3d target = model.tip(q1(8.0));
  for (const Method method : {Method::kSqp, Method::kPaper}) {
    PlannerOptions o = PlannerOptions::forUnits(1.0);
    o.method = method;
    o.restarts = 2;
    o.max_penalty_iterations = 2;
    o.max_iterations = 20;
    for (double poison : {kNaN, kInf}) {
      ObstacleSet obstacles({std::make_shared<Poisoned>(poison, -1.0)});  // poisoned everywhere
      const Planner planner(model, obstacles, 0.0, o);
      const PlanResult plan = planner.plan(target);
      EXPECT_FALSE(plan.success()) << methodName(method);
      EXPECT_NE(plan.reason.find("not a finite number"), std::string::npos)
          << methodName(method) << ": " << plan.reason;
    }
  }
}

// An octomap of one occupied 1-unit cube at the origin, written to `dir`.
std::string cubeMap(const test::TempDir& dir) {
  octomap::OcTree tree(1.0);
  tree.updateNode(octomap::point3d(0.5f, 0.5f, 0.5f), true, true);
  tree.updateInnerOccupancy();
  const std::string file = dir.file("cube.bt");
  EXPECT_TRUE(tree.writeBinary(file));
  return file;
}

// The map under a uniform scale of its transform.
geometry::ObstacleSpec octomapSpec(const std::string& file, double scale) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X.topLeftCorner<3, 3>() *= scale;
  return test::octomapSpec(file, 1.0, X);
}

std::string inputError(const geometry::ObstacleSpec& spec) {
  try {
    geometry::OctreeObstacle map(spec);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(NonFinite, OctomapWhoseTransformOverflowsIsBadInput) {
  test::TempDir dir;
  const std::string file = cubeMap(dir);
  // 1e200: the determinant overflows, so A.inverse() was NaN and every
  // distance NaN; 1e160 and 1e-160: the inverse's cofactors over- or
  // underflow. Each is refused naming the key.
  for (double scale : {1e200, 1e160, 1e-160, 1e10}) {
    const std::string what = inputError(octomapSpec(file, scale));
    EXPECT_NE(what.find("scene.json: obstacles[0].transform: "), std::string::npos)
        << scale << ": " << what;
  }
  // Within the limits the map works, its distances finite and scaled.
  const geometry::OctreeObstacle big(octomapSpec(file, 1e6));
  EXPECT_NEAR(big.signedDistance(Eigen::Vector3d(3e6, 0.5e6, 0.5e6)), 2e6, 1.0);
  const geometry::OctreeObstacle small(octomapSpec(file, 1e-6));
  EXPECT_NEAR(small.signedDistance(Eigen::Vector3d(0.5e-6, 0.5e-6, 0.5e-6)), -0.5e-6, 1e-12);
}

TEST(NonFinite, SceneNumbersBeyondTheLimitsAreBadInputNamingTheKey) {
  const nlohmann::json base = nlohmann::json::parse(R"({
    "units": "mm",
    "robot": {"tubes": [{"radius_of_curvature": 50, "max_length": 100}]},
    "start": {"position": [0, 0, 0], "direction": [0, 0, 1]},
    "obstacles": [{"type": "mesh", "file": "organ.stl"}],
    "target": [1, 2, 30]
  })");
  auto error = [&](const nlohmann::json& scene) {
    try {
      io::parseScene(scene.dump(), "scene.json");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error(base), "");
  auto with = [&](const std::string& pointer, const nlohmann::json& value) {
    nlohmann::json scene = base;
    scene[nlohmann::json::json_pointer(pointer)] = value;
    return error(scene);
  };
  auto expectKey = [](const std::string& what, const std::string& key) {
    EXPECT_EQ(what.rfind("scene.json: " + key + ": ", 0), 0u) << what;
  };
  expectKey(with("/start/position", {1e308, 0, 0}), "start.position[0]");
  expectKey(with("/target", {0, -1e10, 0}), "target[1]");
  expectKey(with("/targets", {{0, 0, 1}, {0, 0, 2e9}}), "targets[1][2]");
  expectKey(with("/start/direction", {1e200, 1e200, 0}), "start.direction[0]");
  expectKey(with("/robot/tubes/0/max_length", 1e300), "robot.tubes[0].max_length");
  expectKey(with("/robot/tubes/0/radius_of_curvature", 1e-320),
            "robot.tubes[0].radius_of_curvature");
  expectKey(with("/clearance", 1e12), "clearance");
  expectKey(with("/planner", {{"field_cell", 1e300}}), "planner.field_cell");
  expectKey(with("/planner", {{"field_margin", 1e300}}), "planner.field_margin");
  expectKey(with("/planner", {{"spacing", 1e-300}}), "planner.spacing");
  expectKey(with("/planner", {{"gradient_step", 1e-320}}), "planner.gradient_step");
  expectKey(with("/planner", {{"mu0", 1e300}}), "planner.mu0");
  // Transforms: 1e100 scale, and a translation of 1e300.
  nlohmann::json scaled =
      nlohmann::json::parse("[[1e100,0,0,0],[0,1e100,0,0],[0,0,1e100,0],[0,0,0,1]]");
  expectKey(with("/obstacles/0/transform", scaled), "obstacles[0].transform[0][0]");
  nlohmann::json moved = nlohmann::json::parse("[1,0,0,1e300, 0,1,0,0, 0,0,1,0, 0,0,0,1]");
  expectKey(with("/obstacles/0/transform", moved), "obstacles[0].transform[3]");
  // Within the entries' limit, the scale with the unit conversion (m in mm: 1000) is not.
  nlohmann::json scene = base;
  scene["obstacles"][0]["units"] = "m";
  scene["obstacles"][0]["transform"] =
      nlohmann::json::parse("[[1e8,0,0,0],[0,1e8,0,0],[0,0,1e8,0],[0,0,0,1]]");
  expectKey(error(scene), "obstacles[0].transform");
  scene["obstacles"][0]["transform"] =
      nlohmann::json::parse("[[1e5,0,0,0],[0,1e-5,0,0],[0,0,1,0],[0,0,0,1]]");
  expectKey(error(scene), "obstacles[0].transform");  // 1e10 times apart
  // The limits themselves are accepted.
  EXPECT_EQ(with("/start/position", {1e9, -1e9, 0}), "");
  EXPECT_EQ(with("/planner", {{"field_cell", 1e-9}, {"spacing", 1e9}}), "");
}

}  // namespace
}  // namespace cannula::planner
