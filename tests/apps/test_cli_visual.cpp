// `cannula export`, `cannula render` and `cannula plan --figure` end to end:
// exit codes, extension dispatch, one-line errors, nothing written on bad input.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>

#include "test_util.h"

namespace {

using Outcome = cannula::test::CliOutcome;

Outcome runCli(const std::string& args) { return cannula::test::runCannula(args); }

int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

// A plan for the example (any configuration will do for drawing).
const char* kPlan =
    R"({"scene": "example.json", "target": [11, 9, 14], "status": "success",
 "tubes": [{"length": 7.089, "rotation": 4.61}, {"length": 6.374, "rotation": 1.758},
           {"length": 3.995, "rotation": 0.415}],
 "tip": [11, 9, 14], "tip_error": 0.0, "cost": 1.15, "min_clearance": 0.49, "time_s": 0.3,
 "method": "paper"})";

bool exists(const std::string& p) { return std::filesystem::exists(p); }

TEST(CliVisual, ExportDispatchesOnTheExtension) {
  cannula::test::TempDir dir;
  const std::string plan = dir.write("plan.json", kPlan);
  const std::string common = "export " + plan + " --scene " + kExample + " --obstacles -o ";
  const struct {
    std::string ext, magic;
  } cases[] = {{"ply", "ply\nformat binary_little_endian 1.0\n"},
               {"stl", "cannula export, units cm"},
               {"obj", "# cannula export, units cm\no tube_outer\n"},
               {"vtk", "# vtk DataFile Version 3.0\n"}};
  for (const auto& c : cases) {
    const std::string out = dir.file("plan." + c.ext);
    const Outcome r = runCli(common + out);
    EXPECT_EQ(r.code, 0) << c.ext << ": " << r.err;
    EXPECT_EQ(cannula::test::readText(out).substr(0, c.magic.size()), c.magic) << c.ext;
    EXPECT_NE(r.err.find("obstacle_vessel"), std::string::npos) << r.err;
  }
  const std::string stl = cannula::test::readText(dir.file("plan.stl"));
  ASSERT_GE(stl.size(), 84u);
  std::uint32_t n = 0;
  for (int i = 3; i >= 0; --i) n = (n << 8) | static_cast<unsigned char>(stl[80 + i]);
  EXPECT_EQ(stl.size(), 84u + 50u * n);
}

TEST(CliVisual, ExportBackboneAndSplit) {
  cannula::test::TempDir dir;
  const std::string plan = dir.write("plan.json", kPlan);
  Outcome r =
      runCli("export " + plan + " --scene " + kExample + " --backbone -o " + dir.file("p.vtk"));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(cannula::test::readText(dir.file("p.vtk")).find("\nLINES 1 "), std::string::npos);
  r = runCli("export " + plan + " --scene " + kExample + " --split --obstacles -o " +
             dir.file("m.ply"));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(exists(dir.file("m.ply")));
  for (const char* name :
       {"tube_outer", "tube_middle", "tube_inner", "obstacle_vessel", "obstacle_gland"})
    EXPECT_TRUE(exists(dir.file(std::string("m.") + name + ".ply"))) << name;
}

// The example's robot with one sphere and a point cloud of 5 points (an XYZ file).
std::string writeCloudScene(cannula::test::TempDir& dir) {
  dir.write("cloud.xyz", "6 12 6\n7 12 6\n8 12 6\n9 12 6\n10 12 6\n");
  return dir.write("cloud.json", R"({
  "name": "cloud", "units": "cm",
  "robot": {"tubes": [
    {"name": "outer", "radius_of_curvature": 10.0, "max_length": 20.0},
    {"name": "middle", "radius_of_curvature": 5.0, "max_length": 20.0},
    {"name": "inner", "radius_of_curvature": 2.0, "max_length": 20.0}]},
  "start": {"position": [10, 10, 0], "direction": [0, 0, 1], "reference": [1, 0, 0]},
  "obstacles": [
    {"type": "sphere", "center": [10.0, 10.5, 6.0], "radius": 1.6, "name": "vessel"},
    {"type": "points", "file": "cloud.xyz", "radius": 0.4, "name": "scan"}],
  "target": [11.0, 9.0, 14.0],
  "planner": {"tolerance": 0.3}})");
}

TEST(CliVisual, PointCloudIsExportedAsSpheresAndDrawnAsDiscs) {
  cannula::test::TempDir dir;
  const std::string plan = dir.write("plan.json", kPlan);
  const std::string scene = writeCloudScene(dir);
  Outcome r =
      runCli("export " + plan + " --scene " + scene + " --obstacles -o " + dir.file("all.obj"));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("obstacle_scan (120 triangles)"), std::string::npos) << r.err;
  EXPECT_NE(cannula::test::readText(dir.file("all.obj")).find("\no obstacle_scan\n"),
            std::string::npos);
  // Over the budget: said even with -q, one line naming the obstacle.
  r = runCli("export " + plan + " --scene " + scene + " --obstacles --cloud-points 2 -q -o " +
             dir.file("few.stl"));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err,
            "cannula: warning: obstacle scan: 2 of 5 points exported as spheres (an even "
            "subsample in file order; the budget is 2 points)\n");
  r = runCli("export " + plan + " --scene " + scene + " --obstacles --cloud-points 0 -o " +
             dir.file("none.stl"));
  EXPECT_EQ(r.code, 2) << r.err;
  r = runCli("render " + plan + " --scene " + scene + " -o " + dir.file("fig.svg"));
  EXPECT_EQ(r.code, 0) << r.err;
  const std::string svg = cannula::test::readText(dir.file("fig.svg"));
  EXPECT_NE(svg.find("class=\"obstacle points\" data-name=\"scan\" data-points=\"5\""),
            std::string::npos);
  EXPECT_EQ(svg.find("class=\"obstacle box\""), std::string::npos);
}

TEST(CliVisual, BadExportInputIsOneLineExitTwoNothingWritten) {
  cannula::test::TempDir dir;
  const std::string plan = dir.write("plan.json", kPlan);
  struct Case {
    std::string args, needle, output;
  };
  const std::vector<Case> cases = {
      {"export " + plan + " --scene " + kExample + " -o " + dir.file("a.xyz"), "-o",
       dir.file("a.xyz")},
      {"export " + plan + " --scene " + kExample + " --backbone -o " + dir.file("b.stl"),
       "--backbone", dir.file("b.stl")},
      {"export " + dir.file("missing.json") + " --scene " + kExample + " -o " + dir.file("c.obj"),
       "missing.json", dir.file("c.obj")},
      {"export " + plan + " --scene " + dir.file("nope.json") + " -o " + dir.file("d.obj"),
       "nope.json", dir.file("d.obj")},
      {"render " + plan + " --scene " + kExample + " -o " + dir.file("e.png"), "-o",
       dir.file("e.png")},
      {"render " + dir.file("missing.json") + " --scene " + kExample + " -o " + dir.file("f.svg"),
       "missing.json", dir.file("f.svg")},
  };
  for (const Case& c : cases) {
    const Outcome r = runCli(c.args);
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << r.err;
    EXPECT_FALSE(exists(c.output)) << c.output;
  }
}

TEST(CliVisual, PlanWithTheWrongTubeCountIsBadInput) {
  cannula::test::TempDir dir;
  const std::string plan = dir.write(
      "two.json",
      R"({"status": "failed", "tubes": [{"length": 1, "rotation": 0}, {"length": 1, "rotation": 0}]})");
  const Outcome r = runCli("render " + plan + " --scene " + kExample + " -o " + dir.file("x.svg"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("two.json: tubes: expected 3 tubes"), std::string::npos) << r.err;
  EXPECT_FALSE(exists(dir.file("x.svg")));
}

TEST(CliVisual, RenderWritesAnSvg) {
  cannula::test::TempDir dir;
  const std::string plan = dir.write("plan.json", kPlan);
  const Outcome r =
      runCli("render " + plan + " --scene " + kExample + " -o " + dir.file("fig.svg"));
  EXPECT_EQ(r.code, 0) << r.err;
  const std::string svg = cannula::test::readText(dir.file("fig.svg"));
  EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
  EXPECT_NE(svg.find("class=\"tube\""), std::string::npos);
}

TEST(CliVisual, PlanFigureIsWrittenBesideThePlan) {
  cannula::test::TempDir dir;
  Outcome r = runCli("plan " + kExample + " -o " + dir.file("plan.json") + " --figure " +
                     dir.file("f.svg"));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(cannula::test::readText(dir.file("f.svg")).find(">success</tspan>"), std::string::npos);
  EXPECT_NE(r.err.find("figure written to"), std::string::npos);
  // A failed plan is drawn too, with its status (a target out of reach: exit 3).
  r = runCli("plan " + kExample + " --target=100,100,100 --seed 1 -o " + dir.file("p2.json") +
             " --figure " + dir.file("f2.svg"));
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(cannula::test::readText(dir.file("f2.svg")).find(">FAILED</tspan>"), std::string::npos);
  // A figure name that is not .svg is refused before planning: nothing written.
  r = runCli("plan " + kExample + " -o " + dir.file("p3.json") + " --figure " + dir.file("f3.png"));
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("--figure"), std::string::npos);
  EXPECT_FALSE(exists(dir.file("p3.json")));
  EXPECT_FALSE(exists(dir.file("f3.png")));
}

TEST(CliVisual, RenderUnderAnotherModelSaysWhereItsTipGoes) {
  // A circular plan drawn with the physical tubes (README, "Robot models").
  cannula::test::TempDir dir;
  const std::string assets = std::string(CANNULA_ASSETS_DIR) + "/example/";
  ASSERT_EQ(runCli("plan " + assets + "nitinol-circular.json -q -o " + dir.file("p.json")).code, 0);
  for (const char* model : {"circular", "bending", "cosserat"}) {
    const std::string svg = dir.file(std::string(model) + ".svg");
    ASSERT_EQ(runCli("render " + dir.file("p.json") + " --scene " + assets + "nitinol-" + model +
                     ".json -o " + svg)
                  .code,
              0)
        << model;
    const std::string text = cannula::test::readText(svg);
    const bool noted = text.find("class=\"replay\"") != std::string::npos;
    EXPECT_EQ(noted, std::string(model) != "circular") << model;
    if (noted) {
      EXPECT_NE(text.find(std::string("model (") + model + ") puts the tip"), std::string::npos);
    }
  }
}

}  // namespace
