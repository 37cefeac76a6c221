// `cannula plan` on scenes whose numbers overflow somewhere inside: each is
// bad input (exit 2, one line naming the file and the key, no output), never
// a crash and never a success (once some of them exited 0 with
// "min_clearance": null for a target inside the obstacle).
#include <gtest/gtest.h>

#include <cfloat>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_util.h"

namespace {

using cannula::test::TempDir;

// One straight tube from z = -100 toward +z, its target at z = -50 (mm).
nlohmann::json baseScene() {
  return nlohmann::json::parse(R"({
    "units": "mm",
    "robot": {"tubes": [{"max_length": 200}]},
    "start": {"position": [0, 0, -100], "direction": [0, 0, 1]},
    "target": [0, 0, -50],
    "planner": {"restarts": 2}
  })");
}

// The box [lo, hi]^3 as an OBJ, faces counter-clockwise seen from outside.
std::string boxObj(const std::string& lo, const std::string& hi) {
  std::ostringstream s;
  for (int i = 0; i < 8; ++i)
    s << "v " << (i & 1 ? hi : lo) << ' ' << (i & 2 ? hi : lo) << ' ' << (i & 4 ? hi : lo) << '\n';
  s << "f 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\n"
       "f 3 7 8\nf 3 8 4\nf 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n";
  return s.str();
}

// An OctoMap .bt whose root's eight children are occupied leaves: a cube of
// 65536 voxels a side about the origin.
std::string fullMap(const std::string& resolution) {
  return "# Octomap OcTree binary file\nid OcTree\nsize 9\nres " + resolution + "\ndata\n" +
         std::string("\xaa\xaa", 2);
}

int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

// Plans `scene` (written into `dir`) and expects bad input whose one line
// starts with the scene's path and `key`.
void expectBadInput(const TempDir& dir, const nlohmann::json& scene, const std::string& key) {
  const std::string path = dir.write("scene.json", scene.dump());
  const std::string out = dir.file("plan.json");
  std::filesystem::remove(out);
  const auto r = cannula::test::runCannula("plan " + path + " -o " + out);
  EXPECT_EQ(r.code, 2) << key << "\n" << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find(path + ": " + key), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(CliNumbers, StartPositionOf1e308IsBadInput) {
  TempDir dir;
  nlohmann::json scene = baseScene();
  scene["start"]["position"] = {1e308, 0, 0};
  expectBadInput(dir, scene, "start.position[0]");
  scene = baseScene();
  scene["target"] = {0, 0, -1e300};
  expectBadInput(dir, scene, "target[2]");
}

TEST(CliNumbers, OctomapScaledBy1e200IsBadInputNotASuccess) {
  // The target lies inside the map's cube at any scale; scaled by 1e200
  // every distance was NaN and the plan "succeeded".
  TempDir dir;
  dir.write("map.bt", fullMap("1"));
  nlohmann::json scene = baseScene();
  scene["obstacles"] = {{{"type", "octomap"}, {"file", "map.bt"}, {"name", "map"}}};
  scene["obstacles"][0]["transform"] =
      nlohmann::json::parse("[[1e200,0,0,0],[0,1e200,0,0],[0,0,1e200,0],[0,0,0,1]]");
  // Without distance fields it exited 0 ("min_clearance": null); with them
  // the field's grid overflowed.
  for (bool fields : {false, true}) {
    scene["planner"]["distance_fields"] = fields;
    expectBadInput(dir, scene, "obstacles[0].transform");
  }
  // Unscaled the same scene is planned, and fails: the target is inside.
  scene["obstacles"][0].erase("transform");
  const std::string path = dir.write("scene.json", scene.dump());
  const auto r = cannula::test::runCannula("plan " + path + " --quiet");
  EXPECT_EQ(r.code, 3) << r.err;
  const auto plan = nlohmann::json::parse(r.out);
  EXPECT_EQ(plan["status"], "failed");
}

TEST(CliNumbers, OctomapOfHugeResolutionIsBadInput) {
  // Resolution 2147483647: the grid of its distance field overflowed int.
  TempDir dir;
  dir.write("map.bt", fullMap("2147483647"));
  nlohmann::json scene = baseScene();
  scene["obstacles"] = {{{"type", "octomap"}, {"file", "map.bt"}}};
  expectBadInput(dir, scene, "obstacles[0]");
}

TEST(CliNumbers, MeshScaledBy1e100IsBadInput) {
  TempDir dir;
  dir.write("box.obj", boxObj("-10", "10"));
  nlohmann::json scene = baseScene();
  scene["obstacles"] = {{{"type", "mesh"}, {"file", "box.obj"}}};
  scene["obstacles"][0]["transform"] =
      nlohmann::json::parse("[[1e100,0,0,0],[0,1e100,0,0],[0,0,1e100,0],[0,0,0,1]]");
  expectBadInput(dir, scene, "obstacles[0].transform");
}

TEST(CliNumbers, MeshOfFltMaxVerticesIsBadInput) {
  TempDir dir;
  dir.write("vast.obj", boxObj("-3.4e38", "3.4e38"));
  nlohmann::json scene = baseScene();
  scene["obstacles"] = {{{"type", "mesh"}, {"file", "vast.obj"}}};
  const std::string path = dir.write("scene.json", scene.dump());
  const auto r = cannula::test::runCannula("plan " + path);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  // Named by the scene's key, or by the mesh file itself.
  EXPECT_TRUE(r.err.find(path + ": obstacles[0]") != std::string::npos ||
              r.err.find(dir.file("vast.obj")) != std::string::npos)
      << r.err;
}

TEST(CliNumbers, FieldCellOrMarginOf1e300IsBadInput) {
  // On a mesh scene the field's nodes were 1e300 away, and the mesh's
  // nearest triangle came back as -1.
  TempDir dir;
  dir.write("box.obj", boxObj("-10", "10"));
  nlohmann::json scene = baseScene();
  scene["obstacles"] = {{{"type", "mesh"}, {"file", "box.obj"}}};
  scene["planner"]["field_cell"] = 1e300;
  expectBadInput(dir, scene, "planner.field_cell");
  scene["planner"].erase("field_cell");
  scene["planner"]["field_margin"] = 1e300;
  expectBadInput(dir, scene, "planner.field_margin");
  // A large but accepted cell plans safely (the grid stays on the box).
  scene["planner"]["field_margin"] = 1.0;
  scene["planner"]["field_cell"] = 1e9;
  scene["target"] = {0, 0, -20};
  const std::string path = dir.write("scene.json", scene.dump());
  const auto r = cannula::test::runCannula("plan " + path + " --quiet");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["status"], "success");
}

}  // namespace
