#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "cannula/core/error.h"
#include "cannula/core/math.h"
#include "cannula/io/scene.h"
#include "cannula/planner/entry_space.h"
#include "test_util.h"

namespace cannula::io {
namespace {

using nlohmann::json;

json validScene() {
  return json::parse(R"({
    "name": "t", "units": "cm",
    "robot": {"tubes": [
      {"name": "outer", "radius_of_curvature": 10.0, "max_length": 20.0, "outer_diameter": 0.2},
      {"name": "middle", "radius_of_curvature": 5.0, "max_length": 20.0},
      {"radius_of_curvature": null, "min_length": 1.0, "max_length": 4.0}
    ]},
    "start": {"position": [10, 10, 0], "direction": [0, 0, 2], "reference": [1, 0, 1]},
    "clearance": 0.1,
    "obstacles": [{"type": "sphere", "center": [10, 12, 8], "radius": 2.0, "name": "vessel"},
                  {"type": "mesh", "file": "meshes/a.stl", "units": "mm",
                   "transform": [[1,0,0,1],[0,1,0,2],[0,0,1,3],[0,0,0,1]]}],
    "target": [11, 9, 14],
    "targets": [[11, 9, 14], [9, 11, 13]],
    "planner": {"tolerance": 0.2, "seed": 7}
  })");
}

Scene parse(const json& j, const std::string& path = "/data/scenes/s.json") {
  return parseScene(j.dump(), path);
}

TEST(Scene, ReadsEveryKey) {
  const Scene s = parse(validScene());
  EXPECT_EQ(s.name, "t");
  EXPECT_EQ(s.units, "cm");
  ASSERT_EQ(s.tubes.size(), 3u);
  EXPECT_NEAR(s.tubes[0].curvature, 0.1, 1e-15);
  EXPECT_NEAR(s.tubes[0].outer_diameter, 0.2, 1e-15);
  EXPECT_EQ(s.tubes[2].curvature, 0.0);
  EXPECT_EQ(s.tubes[2].name, "tube 3");
  EXPECT_EQ(s.tubes[2].min_length, 1.0);
  EXPECT_EQ(s.tubes[1].min_length, 0.0);
  EXPECT_NEAR((s.base.R_WB.col(2) - Eigen::Vector3d(0, 0, 1)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((s.base.R_WB.col(0) - Eigen::Vector3d(1, 0, 0)).norm(), 0.0, 1e-15);
  EXPECT_NEAR(s.clearance, 0.1, 1e-15);
  ASSERT_EQ(s.obstacles.size(), 2u);
  EXPECT_EQ(s.obstacles[0].name, "vessel");
  EXPECT_EQ(s.obstacles[1].name, "mesh #2");
  EXPECT_EQ(s.obstacles[1].kind, geometry::ObstacleKind::kMesh);
  EXPECT_EQ(s.obstacles[1].path(), "/data/scenes/meshes/a.stl");
  EXPECT_NEAR(s.obstacles[1].file()->scale, 0.1, 1e-15);
  EXPECT_EQ(s.obstacles[1].file()->transform(1, 3), 2.0);
  ASSERT_TRUE(s.target.has_value());
  EXPECT_EQ(s.targets.size(), 2u);
  EXPECT_NEAR(s.planner.tolerance, 0.2, 1e-15);
  EXPECT_EQ(s.planner.seed, 7u);
  EXPECT_NEAR(s.planner.spacing, 0.5, 1e-15);  // paper default, already in cm
}

TEST(Scene, PaperDefaultsConvertToSceneUnits) {
  json j = validScene();
  j["units"] = "mm";
  j.erase("planner");
  const Scene mm = parse(j);
  EXPECT_NEAR(mm.planner.tolerance, 3.0, 1e-12);
  EXPECT_NEAR(mm.planner.spacing, 5.0, 1e-12);
  EXPECT_NEAR(mm.planner.mu0, 10.0, 1e-9);
  EXPECT_EQ(mm.planner.restarts, 10);
  EXPECT_EQ(mm.planner.method,
            planner::Method::kSqp);  // the default method; "paper" is the reference
  j["units"] = "m";
  const Scene m = parse(j);
  EXPECT_NEAR(m.planner.tolerance, 0.003, 1e-15);
  EXPECT_NEAR(m.planner.mu0, 1e10, 1e-3);
  j.erase("units");
  EXPECT_EQ(parse(j).units, "mm");  // the contract's default
}

TEST(Scene, BatchTargetsPreferTheList) {
  json j = validScene();
  EXPECT_EQ(batchTargets(parse(j)).size(), 2u);
  j.erase("targets");
  EXPECT_EQ(batchTargets(parse(j)).size(), 1u);
  j.erase("target");
  EXPECT_TRUE(batchTargets(parse(j)).empty());
}

// Every bad input is one line naming the file and the key.
void expectError(const json& j, const std::string& key, const std::string& fragment) {
  try {
    parse(j);
    FAIL() << "no error for " << key;
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("/data/scenes/s.json: " + key + ":"), std::string::npos) << what;
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
}

// A scene of the bending model (CONTRACT section 6).
json bendingScene() {
  json j = validScene();
  j["robot"] = json::parse(R"({"model": "bending", "tubes": [
    {"name": "outer", "length": 20, "curved_length": 8, "radius_of_curvature": 10,
     "outer_diameter": 0.24, "inner_diameter": 0.2, "youngs_modulus": 6e10,
     "translation_min": -15},
    {"length": 30, "radius_of_curvature": 5, "outer_diameter": 0.16, "youngs_modulus": 6e10,
     "shear_modulus": 2e10, "translation_max": -12}
  ]})");
  return j;
}

TEST(Scene, ReadsThePhysicalTubeKeys) {
  const Scene s = parse(bendingScene());
  EXPECT_EQ(s.model, "bending");
  ASSERT_EQ(s.physical_tubes.size(), 2u);
  const kinematics::PhysicalTube& outer = s.physical_tubes[0];
  EXPECT_EQ(outer.name, "outer");
  EXPECT_DOUBLE_EQ(outer.length, 20.0);
  EXPECT_DOUBLE_EQ(outer.curved_length, 8.0);
  EXPECT_DOUBLE_EQ(outer.curvature, 0.1);
  EXPECT_DOUBLE_EQ(outer.inner_diameter, 0.2);
  EXPECT_DOUBLE_EQ(outer.shear_modulus, 6e10 / 2.6);  // the contract's default
  EXPECT_DOUBLE_EQ(outer.translation_min, -15.0);
  const kinematics::PhysicalTube& inner = s.physical_tubes[1];
  EXPECT_EQ(inner.name, "tube 2");
  EXPECT_DOUBLE_EQ(inner.curved_length, 30.0);  // default: the whole tube
  EXPECT_DOUBLE_EQ(inner.inner_diameter, 0.0);
  EXPECT_DOUBLE_EQ(inner.shear_modulus, 2e10);
  // The planner's view: boxes of the exposed lengths.
  ASSERT_EQ(s.tubes.size(), 2u);
  EXPECT_DOUBLE_EQ(s.tubes[0].min_length, 5.0);  // beta_1 >= -15
  EXPECT_DOUBLE_EQ(s.tubes[0].max_length, 20.0);
  EXPECT_DOUBLE_EQ(s.tubes[1].max_length, 10.0);
  EXPECT_EQ(std::string(robotModel(s)->name()), "bending");
  EXPECT_EQ(std::string(robotModel(parse(validScene()))->name()), "circular");
  json c = bendingScene();
  c["robot"]["model"] = "cosserat";
  c["robot"]["integration_tolerance"] = 1e-7;
  c["robot"]["max_step"] = 0.2;
  c["planner"]["allow_unstable"] = true;
  const Scene cs = parse(c);
  EXPECT_EQ(std::string(robotModel(cs)->name()), "cosserat");
  EXPECT_DOUBLE_EQ(cs.cosserat.tolerance, 1e-7);
  EXPECT_DOUBLE_EQ(cs.cosserat.max_step, 0.2);
  EXPECT_TRUE(cs.planner.allow_unstable);
}

TEST(SceneErrors, BadPhysicalTubes) {
  json j = bendingScene();
  j["robot"]["model"] = "rigid";
  expectError(j, "robot.model", "unknown model");
  j = bendingScene();
  j["robot"]["integration_tolerance"] = 1e-8;  // a cosserat key
  expectError(j, "robot.integration_tolerance", "only the \"cosserat\" model");
  j["robot"]["model"] = "cosserat";
  j["robot"]["integration_tolerance"] = 0.5;
  expectError(j, "robot.integration_tolerance", "outside");
  j = bendingScene();
  j["robot"]["tubes"][1].erase("youngs_modulus");
  expectError(j, "robot.tubes[1].youngs_modulus", "missing");
  j = bendingScene();
  j["robot"]["tubes"][0].erase("length");
  expectError(j, "robot.tubes[0].length", "missing");
  j = bendingScene();
  j["robot"]["tubes"][1]["length"] = 10;
  j["robot"]["tubes"][1].erase("translation_max");
  expectError(j, "robot.tubes[1].length", "shorter than tube 1");
  j = bendingScene();
  j["robot"]["tubes"][0]["curved_length"] = 25;
  expectError(j, "robot.tubes[0].curved_length", "longer than the tube");
  j = bendingScene();
  j["robot"]["tubes"][0]["inner_diameter"] = 0.3;
  expectError(j, "robot.tubes[0].inner_diameter", "not below");
  j = bendingScene();
  j["robot"]["tubes"][0]["youngs_modulus"] = -1;
  expectError(j, "robot.tubes[0].youngs_modulus", "");
  j = bendingScene();
  j["robot"]["tubes"][1]["translation_max"] = 1;
  expectError(j, "robot.tubes[1].translation_max", "positive");
  j = bendingScene();
  j["robot"]["tubes"][1]["translation_max"] = -40;  // its tip never reaches the entry
  expectError(j, "robot.tubes[1].translation_max", "below -length");
  j = bendingScene();
  j["robot"]["tubes"][1]["translation_max"] = -26;  // s_2 <= 4, but s_1 >= 5
  expectError(j, "robot.tubes", "no feasible configuration");
}

TEST(SceneErrors, MissingKeys) {
  for (const char* key : {"robot", "start"}) {
    json j = validScene();
    j.erase(key);
    expectError(j, key, "missing");
  }
  json j = validScene();
  j["start"].erase("direction");
  expectError(j, "start.direction", "missing");
  j = validScene();
  j["obstacles"][0].erase("radius");
  expectError(j, "obstacles[0].radius", "missing");
}

TEST(SceneErrors, WrongTypes) {
  json j = validScene();
  j["robot"]["tubes"][1]["radius_of_curvature"] = "five";
  expectError(j, "robot.tubes[1].radius_of_curvature", "expected a number");
  j = validScene();
  j["target"] = {1, 2};
  expectError(j, "target", "expected [x, y, z]");
  j = validScene();
  j["robot"]["tubes"] = json::object();
  expectError(j, "robot.tubes", "expected an array");
  j = validScene();
  j["planner"]["restarts"] = 2.5;
  expectError(j, "planner.restarts", "whole number");
}

TEST(SceneErrors, BadNumbers) {
  json j = validScene();
  j["robot"]["tubes"][0]["radius_of_curvature"] = -3.0;
  expectError(j, "robot.tubes[0].radius_of_curvature", ">= 0");
  j = validScene();
  j["obstacles"][0]["radius"] = -1.0;
  expectError(j, "obstacles[0].radius", "positive");
  // JSON has no NaN or infinity: such literals are invalid JSON, with a position.
  auto replaced = [](const std::string& with) {
    std::string t = validScene().dump();
    const std::string from = "\"radius\":2.0";
    return t.replace(t.find(from), from.size(), "\"radius\":" + with);
  };
  for (const std::string& bad : {std::string("NaN"), std::string("1e999")}) {
    try {
      parseScene(replaced(bad), "/data/scenes/s.json");
      FAIL() << bad;
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("/data/scenes/s.json", 0), 0u) << what;
      EXPECT_NE(what.find("invalid JSON"), std::string::npos) << what;
    }
  }
  j = validScene();
  j["robot"]["tubes"][2]["max_length"] = 0.5;  // below min_length 1.0
  expectError(j, "robot.tubes[2].max_length", "below min_length");
}

TEST(SceneErrors, DegenerateStart) {
  json j = validScene();
  j["start"]["direction"] = {0, 0, 0};
  expectError(j, "start.direction", "zero");
  j = validScene();
  j["start"]["reference"] = {0, 0, -3};
  expectError(j, "start.reference", "parallel");
}

TEST(SceneErrors, ZeroTubes) {
  json j = validScene();
  j["robot"]["tubes"] = json::array();
  expectError(j, "robot.tubes", "at least one tube");
}

TEST(SceneErrors, UnknownNames) {
  json j = validScene();
  j["obstacles"][0]["type"] = "cube";
  expectError(j, "obstacles[0].type", "unknown obstacle type");
  j = validScene();
  j["units"] = "inch";
  expectError(j, "units", "unknown units");
  j = validScene();
  j["obstacles"][1]["units"] = "furlong";
  expectError(j, "obstacles[1].units", "unknown units");
  j = validScene();
  j["planner"]["method"] = "magic";
  expectError(j, "planner.method", "unknown method");
}

TEST(Scene, DistanceFieldKeys) {
  json j = validScene();
  j["units"] = "mm";
  Scene mm = parse(j);
  EXPECT_TRUE(mm.planner.distance_fields);
  EXPECT_NEAR(mm.planner.field_cell, 1.0, 1e-12);  // 0.1 cm
  EXPECT_NEAR(mm.planner.field_margin, 10.0, 1e-12);
  EXPECT_TRUE(mm.planner.field_cache.empty());
  j["planner"]["distance_fields"] = false;
  j["planner"]["field_cell"] = 0.5;
  j["planner"]["field_cache"] = "../cache";
  mm = parse(j);
  EXPECT_FALSE(mm.planner.distance_fields);
  EXPECT_EQ(mm.planner.field_cell, 0.5);
  EXPECT_EQ(mm.planner.field_cache, "/data/cache");  // relative to the scene's folder
  j["planner"]["field_cache"] = "/abs/cache";
  EXPECT_EQ(parse(j).planner.field_cache, "/abs/cache");
  EXPECT_TRUE(parse(j).planner.use_field_cache);
  j["planner"]["field_cache"] = false;  // no cache at all
  EXPECT_FALSE(parse(j).planner.use_field_cache);
  EXPECT_TRUE(parse(j).planner.field_cache.empty());
  j["planner"]["field_cache"] = true;  // the default folder
  EXPECT_TRUE(parse(j).planner.use_field_cache);
  EXPECT_TRUE(parse(j).planner.field_cache.empty());
}

TEST(SceneErrors, BadDistanceFieldKeys) {
  json j = validScene();
  j["planner"]["distance_fields"] = "yes";
  expectError(j, "planner.distance_fields", "true or false");
  j = validScene();
  j["planner"]["field_cell"] = 0;
  expectError(j, "planner.field_cell", "positive");
  j = validScene();
  j["planner"]["field_cache"] = "";
  expectError(j, "planner.field_cache", "empty");
  j["planner"]["field_cache"] = 3;
  expectError(j, "planner.field_cache", "or false");
  j = validScene();
  j["planner"]["field_max_nodes"] = 1 << 30;  // 4 GiB of floats: bad input, not bad_alloc
  expectError(j, "planner.field_max_nodes", "");
  j = validScene();
  j["planner"]["max_restarts"] = -1;
  expectError(j, "planner.max_restarts", "");
  j = validScene();
  j["planner"]["field_max_nodes"] = 3;
  expectError(j, "planner.field_max_nodes", "");
}

// CONTRACT section 8: `points` (with its radius, in scene units) and
// `free_inside` / `cap` on file-backed obstacles.
TEST(Scene, ReadsPointsAndLumenKeys) {
  json j = validScene();
  j["obstacles"] = json::parse(R"([
    {"type": "points", "file": "cloud.ply", "radius": 0.25, "units": "mm"},
    {"type": "mesh", "file": "airway.stl", "free_inside": true, "cap": true},
    {"type": "tetmesh", "file": "v.msh", "free_inside": false}])");
  const Scene s = parse(j);
  ASSERT_EQ(s.obstacles.size(), 3u);
  EXPECT_EQ(s.obstacles[0].kind, geometry::ObstacleKind::kPoints);
  EXPECT_DOUBLE_EQ(s.obstacles[0].file()->radius, 0.25);
  EXPECT_FALSE(s.obstacles[0].file()->free_inside);
  EXPECT_TRUE(s.obstacles[1].file()->free_inside);
  EXPECT_TRUE(s.obstacles[1].file()->cap);
  EXPECT_FALSE(s.obstacles[2].file()->free_inside);
}

TEST(SceneErrors, BadPointsAndLumenKeys) {
  json j = validScene();
  j["obstacles"] = json::parse(R"([{"type": "points", "file": "c.xyz"}])");
  expectError(j, "obstacles[0].radius", "missing");
  j["obstacles"][0]["radius"] = 0.0;
  expectError(j, "obstacles[0].radius", "");
  j["obstacles"] = json::parse(R"([{"type": "mesh", "file": "a.stl", "cap": true}])");
  expectError(j, "obstacles[0].cap", "needs \"free_inside\": true");
  j["obstacles"] = json::parse(R"([{"type": "mesh", "file": "a.stl", "surface": true,
                                     "free_inside": true}])");
  expectError(j, "obstacles[0].free_inside", "no inside");
  j["obstacles"] = json::parse(R"([{"type": "octomap", "file": "a.bt", "free_inside": 1}])");
  expectError(j, "obstacles[0].free_inside", "");
  j["obstacles"] = json::parse(R"([{"type": "cloud", "file": "a.ply"}])");
  expectError(j, "obstacles[0].type", "octomap, points or labelmap");
}

TEST(SceneErrors, BadTransform) {
  json j = validScene();
  j["obstacles"][1]["transform"] = {1, 2, 3};
  expectError(j, "obstacles[1].transform", "4x4");
  j["obstacles"][1]["transform"] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 1, 1}};
  expectError(j, "obstacles[1].transform", "affine");
}

TEST(SceneErrors, InvalidJsonNamesLineAndColumn) {
  try {
    parseScene("{\n  \"units\": \"cm\",\n  \"robot\": [1, 2,, 3]\n}", "/x/s.json");
    FAIL();
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("/x/s.json:3:", 0), 0u) << what;
    EXPECT_NE(what.find("invalid JSON"), std::string::npos) << what;
  }
}

TEST(SceneErrors, MissingFile) {
  try {
    loadScene("/nonexistent/scene.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/scene.json: cannot read file"),
              std::string::npos)
        << e.what();
  }
}

TEST(SceneErrors, TopLevelMustBeAnObject) {
  try {
    parseScene("[1, 2]", "/x/s.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("top level"), std::string::npos);
  }
}

// start.region and start.direction_cone (CONTRACT section 7).
TEST(Scene, ReadsAFreeEntry) {
  json j = validScene();
  EXPECT_EQ(parse(j).planner.entry, nullptr);  // fixed: nothing added
  j["start"]["region"] = {
      {"type", "disc"}, {"center", {10, 10, 0}}, {"normal", {0, 0, 3}}, {"radius", 2.0}};
  j["start"]["direction_cone"] = 30.0;
  Scene s = parse(j);
  ASSERT_NE(s.planner.entry, nullptr);
  const planner::EntrySpace& e = *s.planner.entry;
  EXPECT_TRUE(e.free());
  EXPECT_NEAR(e.cone(), kPi / 6.0, 1e-15);
  ASSERT_TRUE(e.region().has_value());
  EXPECT_EQ(e.region()->kind, planner::EntryRegion::Kind::kDisc);
  EXPECT_NEAR((e.region()->normal - Eigen::Vector3d(0, 0, 1)).norm(), 0.0, 1e-15);
  EXPECT_EQ(e.region()->radius, 2.0);
  EXPECT_EQ(e.nominal().position, Eigen::Vector3d(10, 10, 0));
  // The nominal pose's frame is the scene's base (the reference rule).
  EXPECT_NEAR((e.base(e.nominal()).R_WB - s.base.R_WB).norm(), 0.0, 1e-15);

  j["start"]["region"] = {{"type", "sphere"}, {"center", {10, 10, 1}}, {"radius", 1.0}};
  j["start"].erase("direction_cone");
  s = parse(j);
  EXPECT_EQ(s.planner.entry->region()->kind, planner::EntryRegion::Kind::kSphere);
  EXPECT_EQ(s.planner.entry->cone(), 0.0);

  j["start"]["region"] = {{"type", "points"}, {"points", {{10, 10, 0}, {11, 10, 0}}}};
  s = parse(j);
  EXPECT_EQ(s.planner.entry->region()->points.size(), 2u);

  // A cone alone frees the direction only.
  j["start"].erase("region");
  j["start"]["direction_cone"] = 5;
  s = parse(j);
  EXPECT_TRUE(s.planner.entry->free());
  EXPECT_FALSE(s.planner.entry->region().has_value());
  j["start"]["direction_cone"] = 0;
  EXPECT_EQ(parse(j).planner.entry, nullptr);
}

TEST(Scene, ReadsAMeshRegionInItsUnits) {
  test::TempDir dir;
  // One triangle in mm; the scene is in cm.
  dir.write("patch.obj", "v 100 100 0\nv 120 100 0\nv 100 120 0\nf 1 2 3\n");
  json j = validScene();
  j["obstacles"] = json::array();
  j["start"]["region"] = {{"type", "mesh"}, {"file", "patch.obj"}, {"units", "mm"}};
  j["start"]["position"] = {10.5, 10.5, 0};
  const Scene s = parseScene(j.dump(), dir.file("s.json"));
  ASSERT_NE(s.planner.entry, nullptr);
  const planner::EntryRegion& g = *s.planner.entry->region();
  EXPECT_EQ(g.kind, planner::EntryRegion::Kind::kMesh);
  ASSERT_EQ(g.triangles.size(), 1u);
  EXPECT_NEAR(g.distance({11, 10, 0}), 0.0, 1e-12);
  EXPECT_NEAR(g.distance({10.5, 10.5, 2}), 2.0, 1e-12);
  // A nominal entry off the patch is bad input.
  j["start"]["position"] = {13, 13, 0};
  try {
    parseScene(j.dump(), dir.file("s.json"));
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("start.position: "), std::string::npos) << e.what();
  }
  // A patch that does not load names the file and the key.
  j["start"]["position"] = {10.5, 10.5, 0};
  j["start"]["region"]["file"] = "missing.stl";
  try {
    parseScene(j.dump(), dir.file("s.json"));
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("start.region.file: "), std::string::npos) << what;
    EXPECT_NE(what.find("missing.stl"), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
}

TEST(Scene, RejectsBadFreeEntries) {
  json j = validScene();
  j["start"]["region"] = {{"type", "cube"}, {"center", {10, 10, 0}}, {"radius", 1.0}};
  expectError(j, "start.region.type", "unknown region type \"cube\"");
  j["start"]["region"] = {{"type", "sphere"}, {"center", {10, 10, 0}}, {"radius", -1.0}};
  expectError(j, "start.region.radius", "negative");
  j["start"]["region"] = {
      {"type", "disc"}, {"center", {10, 10, 0}}, {"normal", {0, 0, 1}}, {"radius", -0.5}};
  expectError(j, "start.region.radius", "negative");
  j["start"]["region"] = {
      {"type", "disc"}, {"center", {10, 10, 0}}, {"normal", {0, 0, 0}}, {"radius", 1.0}};
  expectError(j, "start.region.normal", "zero");
  j["start"]["region"] = {{"type", "points"}, {"points", json::array()}};
  expectError(j, "start.region.points", "empty");
  j["start"]["region"] = {{"type", "sphere"}, {"center", {10, 10, 5}}, {"radius", 1.0}};
  expectError(j, "start.position", "outside start.region");
  j["start"]["region"] = {{"type", "points"}, {"points", {{10, 10, 0.1}}}};
  expectError(j, "start.position", "outside start.region");
  j["start"].erase("region");
  for (double bad : {180.0, 200.0, -1.0}) {
    j["start"]["direction_cone"] = bad;
    expectError(j, "start.direction_cone", "outside [0, 180)");
  }
  j["start"]["direction_cone"] = 179.0;
  EXPECT_NO_THROW(parse(j));
}

}  // namespace
}  // namespace cannula::io
