// End-to-end tests of the `cannula` executable: exit codes, output files and
// one-line errors (CONTRACT section 5).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace {

using Outcome = cannula::test::CliOutcome;

Outcome runCli(const std::string& args) { return cannula::test::runCannula(args); }

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

TEST(Cli, PlansTheExample) {
  cannula::test::TempDir dir;
  const std::string plan = dir.file("plan.json");
  const Outcome r = runCli("plan " + kExample + " -o " + plan);
  EXPECT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(cannula::test::readText(plan));
  EXPECT_EQ(j["status"], "success");
  EXPECT_EQ(j["tubes"].size(), 3u);
  EXPECT_LE(j["tip_error"].get<double>(), 0.3);
  EXPECT_GT(j["min_clearance"].get<double>(), 0.0);
  EXPECT_NE(r.err.find("success"), std::string::npos);
}

TEST(Cli, PlanToStdoutIsOneJsonLine) {
  const Outcome r = runCli("plan " + kExample + " --quiet");
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(lines(r.out), 1);
  EXPECT_EQ(nlohmann::json::parse(r.out)["scene"], kExample);
  EXPECT_TRUE(r.err.empty()) << r.err;
}

TEST(Cli, TargetOptionWithEqualsAndNegativeCoordinates) {
  // An unreachable target behind the start: a failed plan, still written, exit 3.
  cannula::test::TempDir dir;
  const std::string plan = dir.file("plan.json");
  const Outcome r = runCli("plan " + kExample + " --target=-30,10,-40 -o " + plan + " --quiet");
  EXPECT_EQ(r.code, 3) << r.err;
  const auto j = nlohmann::json::parse(cannula::test::readText(plan));
  EXPECT_EQ(j["status"], "failed");
  EXPECT_EQ(j["target"], nlohmann::json::parse("[-30.0, 10.0, -40.0]"));
  EXPECT_FALSE(j["reason"].get<std::string>().empty());
}

TEST(Cli, TargetOptionWithSpace) {
  const Outcome r = runCli("plan " + kExample + " --target 9,11,13 --quiet");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["target"], nlohmann::json::parse("[9.0, 11.0, 13.0]"));
}

void expectBadInput(const std::string& args, const std::string& fragment,
                    const std::string& output = "") {
  const Outcome r = runCli(args);
  EXPECT_EQ(r.code, 2) << args << "\n" << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find(fragment), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  if (!output.empty()) {
    EXPECT_FALSE(std::filesystem::exists(output)) << output;
  }
}

TEST(Cli, BadInputIsOneLineExitTwoAndNoOutput) {
  cannula::test::TempDir dir;
  const std::string out = dir.file("plan.json");
  expectBadInput("plan /nonexistent.json -o " + out, "/nonexistent.json: cannot read file", out);
  const std::string bad = dir.write("bad.json", "{\"units\": \"cm\",,}");
  expectBadInput("plan " + bad + " -o " + out, bad + ":1:", out);
  auto scene = nlohmann::json::parse(cannula::test::readText(kExample));
  scene.erase("target");
  scene.erase("targets");
  const std::string no_target = dir.write("nt.json", scene.dump());
  expectBadInput("plan " + no_target + " -o " + out, no_target + ": target: missing", out);
  expectBadInput("plan " + kExample + " --target=1,2 -o " + out, "--target", out);
  expectBadInput("plan " + kExample + " --target=1,x,3 -o " + out, "--target", out);
  expectBadInput("plan " + kExample + " --target=1,2,nan -o " + out, "--target", out);
  expectBadInput("frobnicate", "frobnicate");
}

// A scene that lists targets but gives none to `plan` is refused before the
// planner's set-up: no global-stage table is built (or written to the cache).
TEST(Cli, PlanWithoutATargetIsRefusedBeforeTheSetUp) {
  cannula::test::TempDir dir;
  const std::string out = dir.file("plan.json");
  auto scene = nlohmann::json::parse(cannula::test::readText(kExample));
  const nlohmann::json target = scene.contains("target") ? scene["target"] : scene["targets"][0];
  scene.erase("target");
  scene["targets"] = nlohmann::json::array({target});
  const std::string listed = dir.write("listed.json", scene.dump());
  const std::string cache = dir.file("cache");
  std::filesystem::create_directories(cache);
  ::setenv("CANNULA_FIELD_CACHE", cache.c_str(), 1);
  expectBadInput("plan " + listed + " -o " + out, listed + ": target: missing (the scene lists",
                 out);
  EXPECT_TRUE(std::filesystem::is_empty(cache));
  // The same scene with --target plans, and its table goes to the cache.
  const Outcome ok = runCli("plan " + listed + " --target " + target[0].dump() + "," +
                            target[1].dump() + "," + target[2].dump() + " -q -o " + out);
  ::unsetenv("CANNULA_FIELD_CACHE");
  EXPECT_EQ(ok.code, 0) << ok.err;
  EXPECT_FALSE(std::filesystem::is_empty(cache));
}

TEST(Cli, MissingOrCorruptOctomapIsOneLineExitTwo) {
  cannula::test::TempDir dir;
  const std::string out = dir.file("plan.json");
  auto scene = nlohmann::json::parse(cannula::test::readText(kExample));
  scene["obstacles"].push_back({{"type", "octomap"}, {"file", "map.bt"}, {"units", "m"}});
  const std::string path = dir.write("s.json", scene.dump());
  // Missing: the scene's key and the resolved file.
  expectBadInput("plan " + path + " -o " + out,
                 path + ": obstacles[6].file: cannot read \"" + dir.file("map.bt"), out);
  // Corrupt: a valid header, then data cut short.
  dir.write("map.bt",
            std::string("# Octomap OcTree binary file\nid OcTree\nsize 9\nres 0.01\ndata\n") +
                std::string(1, '\x03'));
  expectBadInput("plan " + path + " -o " + out, dir.file("map.bt") + ": byte ", out);
}

TEST(Cli, BadMeshOrTetMeshFileIsOneLineExitTwoNamingTheFile) {
  cannula::test::TempDir dir;
  const std::string out = dir.file("plan.json");
  auto withObstacle = [&](const std::string& type, const std::string& file) {
    auto scene = nlohmann::json::parse(cannula::test::readText(kExample));
    scene["obstacles"].push_back({{"type", type}, {"file", file}, {"units", "mm"}});
    return dir.write(type + "-" + file + ".json", scene.dump());
  };
  // Missing: the scene's key and the resolved file.
  const std::string missing = withObstacle("mesh", "organ.stl");
  expectBadInput("plan " + missing + " -o " + out,
                 missing + ": obstacles[6].file: " + dir.file("organ.stl") + ": no such file", out);
  // Truncated binary STL: 80-byte header, a count of 12 triangles, 1 of them.
  std::string stl(80, ' ');
  const unsigned char count[4] = {12, 0, 0, 0};
  stl.append(reinterpret_cast<const char*>(count), 4);
  stl.append(50, '\0');
  dir.write("cut.stl", stl);
  expectBadInput("plan " + withObstacle("mesh", "cut.stl") + " -o " + out,
                 dir.file("cut.stl") + ": ", out);
  // A NaN vertex.
  dir.write("nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n");
  expectBadInput("plan " + withObstacle("mesh", "nan.obj") + " -o " + out,
                 dir.file("nan.obj") + ": ", out);
  // A .msh without tetrahedra.
  dir.write("tris.msh",
            "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n"
            "$EndNodes\n$Elements\n1\n1 2 0 1 2 3\n$EndElements\n");
  expectBadInput("plan " + withObstacle("tetmesh", "tris.msh") + " -o " + out,
                 dir.file("tris.msh") + ": no tetrahedra", out);
  // A syntax error names the line.
  dir.write("bad.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1\n1 0 zero 0\n$EndNodes\n");
  expectBadInput("plan " + withObstacle("tetmesh", "bad.msh") + " -o " + out,
                 dir.file("bad.msh") + ": line 6: \"zero\" is not a number", out);
}

// --time-limit and --max-restarts reach the planner: a huge limit means
// none (not "time limit reached"), and the cap counts the restarts run.
TEST(Cli, PlanTakesATimeLimitAndARestartCap) {
  const Outcome huge = runCli("plan " + kExample + " --quiet --time-limit 1e300");
  EXPECT_EQ(huge.code, 0) << huge.err;
  const auto plan = nlohmann::json::parse(huge.out);
  EXPECT_EQ(plan["status"], "success");
  const Outcome capped =
      runCli("plan " + kExample + " --quiet --target=10,10,500 --max-restarts 13");
  EXPECT_EQ(capped.code, 3) << capped.err;
  const auto failed = nlohmann::json::parse(capped.out);
  EXPECT_EQ(failed["restarts"], 13);
  EXPECT_NE(failed["reason"].get<std::string>().find("no valid plan in 13 restarts"),
            std::string::npos)
      << failed["reason"];
  EXPECT_EQ(runCli("plan " + kExample + " --quiet --max-restarts -1").code, 2);
  EXPECT_EQ(runCli("plan " + kExample + " --quiet --time-limit -5").code, 2);
}

TEST(Cli, HelpDocumentsEveryPlanFlag) {
  const Outcome r = runCli("plan --help");
  EXPECT_EQ(r.code, 0);
  for (const char* flag :
       {"--target", "--output", "--seed", "--time-limit", "--max-restarts", "--quiet"})
    EXPECT_NE(r.out.find(flag), std::string::npos) << flag;
}

// `plan` and `batch` plan a mesh scene alike: both use the scene's distance
// field (the batch's rows are checked against the library's planner in
// test_batch), and `plan` says it built one.
TEST(Cli, PlanAndBatchAgreeOnAMeshSceneWithADistanceField) {
  cannula::test::TempDir dir;
  dir.write("box.off",
            "OFF\n8 12 0\n9 9.5 5\n11 9.5 5\n9 11.5 5\n11 11.5 5\n9 9.5 7\n11 9.5 7\n9 11.5 7\n11 "
            "11.5 7\n"
            "3 0 2 1\n3 1 2 3\n3 4 5 6\n3 5 7 6\n3 0 1 4\n3 1 5 4\n"
            "3 2 6 3\n3 3 6 7\n3 0 4 2\n3 2 4 6\n3 1 3 5\n3 3 7 5\n");
  dir.write("mesh.json", R"({"name": "mesh", "units": "cm",
  "robot": {"tubes": [{"radius_of_curvature": 10, "max_length": 20},
                      {"radius_of_curvature": 5, "max_length": 20},
                      {"radius_of_curvature": 2, "max_length": 20}]},
  "start": {"position": [10, 10, 0], "direction": [0, 0, 1], "reference": [1, 0, 0]},
  "obstacles": [{"type": "mesh", "file": "box.off", "units": "cm", "name": "box"}],
  "targets": [[11, 9, 14]],
  "planner": {"restarts": 4, "seed": 3, "field_cell": 0.2}})");
  const cannula::test::CliOutcome plan =
      cannula::test::runCannula("plan " + dir.file("mesh.json") + " --target=11,9,14");
  ASSERT_EQ(plan.code, 0) << plan.err;
  EXPECT_NE(plan.err.find("distance field of box:"), std::string::npos) << plan.err;
  const cannula::test::CliOutcome batch =
      cannula::test::runCannula("batch " + dir.file("mesh.json") + " -q");
  ASSERT_EQ(batch.code, 0) << batch.err;
  const auto a = nlohmann::json::parse(plan.out);
  const auto b = nlohmann::json::parse(batch.out.substr(0, batch.out.find('\n')));
  EXPECT_EQ(a["evaluations"], b["evaluations"]);
  EXPECT_EQ(a["tubes"], b["tubes"]);
  EXPECT_EQ(a["cost"], b["cost"]);

  // Piped, `plan` prints no status line; on a terminal (util-linux's
  // `script` gives it one) it says what it is doing, on one redrawn line.
  EXPECT_EQ(plan.err.find('\r'), std::string::npos) << plan.err;
  EXPECT_EQ(plan.err.find("planning ..."), std::string::npos) << plan.err;
  const std::string typescript = dir.file("typescript");
  const std::string command = std::string(CANNULA_EXECUTABLE) + " plan " + dir.file("mesh.json") +
                              " --target=11,9,14 --no-field-cache -o " + dir.file("p.json");
  const int status = std::system(
      ("script -qec '" + command + "' " + typescript + " </dev/null >/dev/null").c_str());
  if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) == 127)
    GTEST_SKIP() << "util-linux's script is not available";
  const std::string seen = cannula::test::readText(typescript);
  for (const char* step :
       {"\rcannula: loading 1 obstacle ...", "\rcannula: distance field of box (0 of 1 done) ...",
        "\rcannula: distance fields: 1 of 1 done ...", "\rcannula: planning ...",
        // 6 restarts: the global stage's 2 and the scene's 4 random ones.
        "\rcannula: planning (sqp method): restart 1 of 6 ..."})
    EXPECT_NE(seen.find(step), std::string::npos) << step << "\n" << seen;
  // Cleared before the summary.
  EXPECT_NE(seen.find("\r\033[Kcannula: mesh: success"), std::string::npos) << seen;
  // -q: neither.
  std::system(
      ("script -qec '" + command + " -q' " + typescript + " </dev/null >/dev/null").c_str());
  EXPECT_EQ(cannula::test::readText(typescript).find("cannula:"), std::string::npos);
}

// --json-summary: the run's numbers as one JSON object for scripts.
TEST(Cli, PlanWritesAJsonSummary) {
  cannula::test::TempDir dir;
  const std::string summary = dir.file("summary.json");
  Outcome r =
      runCli("plan " + kExample + " -q -o " + dir.file("plan.json") + " --json-summary " + summary);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  const auto j = nlohmann::json::parse(cannula::test::readText(summary));
  const auto plan = nlohmann::json::parse(cannula::test::readText(dir.file("plan.json")));
  EXPECT_EQ(j["status"], "success");
  EXPECT_EQ(j["scene"], kExample);
  EXPECT_EQ(j["output"], dir.file("plan.json"));
  EXPECT_EQ(j["restarts"], plan["restarts"]);
  EXPECT_EQ(j["plan_s"], plan["time_s"]);
  EXPECT_GE(j["load_s"].get<double>(), 0.0);
  EXPECT_TRUE(j["fields"].is_array());
  // "-": standard error, one line; a failed plan says so and why.
  r = runCli("plan " + kExample + " -q --target=-30,10,-40 --json-summary -");
  EXPECT_EQ(r.code, 3);
  ASSERT_EQ(lines(r.err), 1) << r.err;
  const auto failed = nlohmann::json::parse(r.err);
  EXPECT_EQ(failed["status"], "failed");
  EXPECT_FALSE(failed["reason"].get<std::string>().empty());
  // Not the plan's own file.
  r = runCli("plan " + kExample + " -o " + dir.file("x.json") + " --json-summary " +
             dir.file("x.json"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--json-summary"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.json")));
}

}  // namespace

// The field cache is on by default in the user's cache folder
// ($XDG_CACHE_HOME/cannula, else ~/.cache/cannula), holds the field and the
// preprocessed mesh, and --no-field-cache or CANNULA_FIELD_CACHE=off turn it
// off; a bad CANNULA_CACHE_SIZE is bad input.
TEST(Cli, FieldCacheOnByDefaultInTheUsersCacheFolder) {
  cannula::test::TempDir dir;
  auto scene = nlohmann::json::parse(cannula::test::readText(kExample));
  // A small tetrahedron far from the robot (mm in a cm scene).
  dir.write("tet.stl",
            "solid t\n"
            "facet normal 0 0 0\nouter loop\nvertex 900 900 900\nvertex 910 900 900\n"
            "vertex 900 910 900\nendloop\nendfacet\n"
            "facet normal 0 0 0\nouter loop\nvertex 900 900 900\nvertex 900 900 910\n"
            "vertex 910 900 900\nendloop\nendfacet\n"
            "facet normal 0 0 0\nouter loop\nvertex 900 900 900\nvertex 900 910 900\n"
            "vertex 900 900 910\nendloop\nendfacet\n"
            "facet normal 0 0 0\nouter loop\nvertex 910 900 900\nvertex 900 900 910\n"
            "vertex 900 910 900\nendloop\nendfacet\nendsolid t\n");
  scene["obstacles"].push_back({{"type", "mesh"}, {"file", "tet.stl"}, {"units", "mm"}});
  const std::string path = dir.write("s.json", scene.dump());
  const std::string plan = " plan " + path + " -o " + dir.file("plan.json");
  const auto entries = [](const std::string& folder) {
    std::vector<std::string> kinds;
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(folder, ec))
      kinds.push_back(e.path().extension().string());
    std::sort(kinds.begin(), kinds.end());
    return kinds;
  };
  const std::string env = "env -u CANNULA_FIELD_CACHE -u CANNULA_CACHE_SIZE ";
  const std::string xdg = "XDG_CACHE_HOME=" + dir.file("xdg") + " ";
  auto r =
      cannula::test::runCannula("--version >/dev/null; " + env + xdg + CANNULA_EXECUTABLE + plan);
  ASSERT_LE(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("built in"), std::string::npos) << r.err;
  // The exact mesh, its field and the global stage's table of the robot.
  EXPECT_EQ(entries(dir.file("xdg/cannula")), (std::vector<std::string>{".mesh", ".sdf", ".tips"}));
  r = cannula::test::runCannula("--version >/dev/null; " + env + xdg + CANNULA_EXECUTABLE + plan);
  EXPECT_NE(r.err.find("read from the cache"), std::string::npos) << r.err;

  // Without XDG_CACHE_HOME: ~/.cache/cannula.
  r = cannula::test::runCannula("--version >/dev/null; " + env + "-u XDG_CACHE_HOME HOME=" +
                                dir.file("home") + " " + CANNULA_EXECUTABLE + plan);
  EXPECT_EQ(entries(dir.file("home/.cache/cannula")).size(), 3u) << r.err;

  // Off by the flag or the variable: nothing read or written.
  const std::string xdg2 = "XDG_CACHE_HOME=" + dir.file("xdg2") + " ";
  r = cannula::test::runCannula("--version >/dev/null; " + env + xdg2 + CANNULA_EXECUTABLE + plan +
                                " --no-field-cache");
  EXPECT_NE(r.err.find("built in"), std::string::npos) << r.err;
  r = cannula::test::runCannula("--version >/dev/null; " + env + xdg2 + "CANNULA_FIELD_CACHE=off " +
                                CANNULA_EXECUTABLE + plan);
  EXPECT_NE(r.err.find("built in"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("xdg2")));

  r = cannula::test::runCannula("--version >/dev/null; " + env + xdg2 + "CANNULA_CACHE_SIZE=lots " +
                                CANNULA_EXECUTABLE + plan);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("CANNULA_CACHE_SIZE"), std::string::npos) << r.err;
  EXPECT_EQ(cannula::test::splitLines(r.err).size(), 1u) << r.err;
}
