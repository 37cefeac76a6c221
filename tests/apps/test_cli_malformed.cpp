// The `cannula` executable on hostile and malformed files (issue 10): a FIFO,
// a device or a folder, header counts beyond the file, a mesh that makes
// assimp abort, a scene too large to parse. Each is bad input: exit 2, one
// line on stderr naming the file (and the scene key), nothing on stdout and
// no output file.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace {

using Outcome = cannula::test::CliOutcome;

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

// Runs `cannula ARGS` under a 60 s kill timer: a run that blocks on a FIFO or
// reads /dev/zero forever fails the test (code 137) instead of hanging it.
Outcome runBounded(const std::string& args) {
  cannula::test::TempDir dir;
  const std::string err_file = dir.file("stderr");
  const std::string cmd = "timeout -s KILL 60 " + std::string(CANNULA_EXECUTABLE) + " " + args +
                          " </dev/null 2>" + err_file;
  Outcome r;
  FILE* pipe = popen(cmd.c_str(), "r");
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.out.append(buf.data(), n);
  const int status = pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = cannula::test::readText(err_file);
  return r;
}

// Exit 2, one stderr line holding every fragment, no stdout, no output file.
void expectBadInput(const std::string& args, const std::vector<std::string>& fragments,
                    const std::string& output) {
  const Outcome r = runBounded(args);
  EXPECT_EQ(r.code, 2) << args << "\n" << r.err;
  EXPECT_EQ(cannula::test::splitLines(r.err).size(), 1u) << r.err;
  for (const std::string& f : fragments)
    EXPECT_NE(r.err.find(f), std::string::npos) << f << "\n" << r.err;
  EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_FALSE(std::filesystem::exists(output)) << output;
}

class CliMalformed : public ::testing::Test {
 protected:
  // The example scene with one more obstacle reading `file`.
  std::string sceneWith(const std::string& type, const std::string& file) {
    auto scene = nlohmann::json::parse(cannula::test::readText(kExample));
    scene["obstacles"].push_back({{"type", type}, {"file", file}, {"units", "mm"}});
    return dir_.write("scene-" + std::to_string(count_++) + ".json", scene.dump());
  }
  cannula::test::TempDir dir_;
  int count_ = 0;
  const std::string out_ = dir_.file("plan.json");
};

TEST_F(CliMalformed, FifoAsSceneAndAsEveryObstacleFile) {
  const std::string fifo = dir_.file("pipe");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  expectBadInput("plan " + fifo + " -o " + out_, {fifo + ": ", "FIFO"}, out_);
  expectBadInput("batch " + fifo + " -o " + out_, {fifo + ": ", "FIFO"}, out_);
  for (const auto& [type, name] : std::vector<std::pair<std::string, std::string>>{
           {"mesh", "pipe.stl"}, {"tetmesh", "pipe.msh"}, {"octomap", "pipe.bt"}}) {
    ASSERT_EQ(::mkfifo(dir_.file(name).c_str(), 0600), 0);
    const std::string scene = sceneWith(type, name);
    expectBadInput("plan " + scene + " -o " + out_,
                   {scene + ": obstacles[6].file: ", dir_.file(name), "FIFO"}, out_);
  }
}

TEST_F(CliMalformed, DevZeroAndAFolderAsSceneAndAsMesh) {
  expectBadInput("plan /dev/zero -o " + out_, {"/dev/zero: ", "device"}, out_);
  expectBadInput("plan " + dir_.path().string() + " -o " + out_,
                 {dir_.path().string() + ": ", "folder"}, out_);
  for (const std::string& file : {std::string("/dev/zero"), std::string("/dev/urandom")}) {
    const std::string scene = sceneWith("mesh", file);
    expectBadInput("plan " + scene + " -o " + out_,
                   {scene + ": obstacles[6].file: " + file, "device"}, out_);
  }
  ::mkdir(dir_.file("folder.stl").c_str(), 0755);
  const std::string scene = sceneWith("mesh", "folder.stl");
  expectBadInput("plan " + scene + " -o " + out_, {dir_.file("folder.stl"), "folder"}, out_);
}

TEST_F(CliMalformed, HeaderCountsBeyondTheFile) {
  // Binary STL claiming 2^31 triangles.
  dir_.write("huge.stl", std::string(80, ' ') + std::string("\0\0\0\x80", 4));
  expectBadInput("plan " + sceneWith("mesh", "huge.stl") + " -o " + out_,
                 {dir_.file("huge.stl") + ": the binary STL header says 2147483648 triangles"},
                 out_);
  // ASCII PLY claiming 99,999,999 vertices (assimp spins on it for minutes).
  dir_.write("many.ply",
             "ply\nformat ascii 1.0\nelement vertex 99999999\nproperty float x\nproperty float y\n"
             "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
             "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expectBadInput("plan " + sceneWith("mesh", "many.ply") + " -o " + out_,
                 {dir_.file("many.ply") + ": line 3: the header says 99999999 vertex elements"},
                 out_);
  // OFF with 4e9 faces (std::bad_alloc as the whole message before).
  dir_.write("huge.off", "OFF\n3 4000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expectBadInput("plan " + sceneWith("mesh", "huge.off") + " -o " + out_,
                 {dir_.file("huge.off") + ": the header says 4000000000 faces"}, out_);
  // VTK with POINTS 1e18 (std::length_error, an "internal error" with exit 1).
  dir_.write("huge.vtk",
             "# vtk DataFile Version 4.2\nx\nASCII\nDATASET UNSTRUCTURED_GRID\n"
             "POINTS 1000000000000000000 double\n0 0 0\n");
  expectBadInput("plan " + sceneWith("tetmesh", "huge.vtk") + " -o " + out_,
                 {dir_.file("huge.vtk") + ": line 5: ", "1000000000000000000 points"}, out_);
  // TetGen numbered up to 2^63 - 1 and past it (signed overflow before).
  dir_.write("big.node",
             "4 3 0 0\n9223372036854775806 0 0 0\n9223372036854775807 1 0 0\n"
             "-9223372036854775808 0 1 0\n-9223372036854775807 0 0 1\n");
  dir_.write("big.ele", "1 4 0\n1 1 2 3 4\n");
  expectBadInput("plan " + sceneWith("tetmesh", "big.node") + " -o " + out_,
                 {dir_.file("big.node") + ": line 4: ", "overflows"}, out_);
  // OctoMap resolution beyond float.
  dir_.write("huge.bt", std::string("# Octomap OcTree binary file\nid OcTree\nsize 2\nres 1e300\n"
                                    "data\n") +
                            std::string("\x02\x00", 2));
  expectBadInput("plan " + sceneWith("octomap", "huge.bt") + " -o " + out_,
                 {dir_.file("huge.bt") + ": line 4: res 1e300"}, out_);
}

TEST_F(CliMalformed, MeshThatMakesAssimpAbortIsBadInput) {
  // An empty face: assimp 5.2 fails an ai_assert in its triangulation and
  // calls abort(); the import runs in a child, whose death is reported.
  dir_.write("abort.ply",
             "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
             "property float z\nelement face 4\nproperty list uchar int vertex_indices\n"
             "end_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n0\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  expectBadInput("plan " + sceneWith("mesh", "abort.ply") + " -o " + out_,
                 {dir_.file("abort.ply") + ": cannot read the mesh: "}, out_);
  // batch: nothing written either.
  expectBadInput("batch " + sceneWith("mesh", "abort.ply") + " -o " + dir_.file("rows.jsonl"),
                 {dir_.file("abort.ply") + ": cannot read the mesh: "}, dir_.file("rows.jsonl"));
}

TEST_F(CliMalformed, SceneTooLargeToParseIsBadInput) {
  // Ten million spheres are half a gigabyte of JSON whose parsed tree would
  // take several more: a scene may have at most 64 MiB. 1.5 million spheres
  // (some 70 MB) are enough to pass that cap.
  auto scene = nlohmann::json::parse(cannula::test::readText(kExample));
  scene.erase("obstacles");
  std::string text = scene.dump();
  std::string spheres = "\"obstacles\":[";
  const std::string one = "{\"type\":\"sphere\",\"center\":[90,90,90],\"radius\":0.5},";
  spheres.reserve(one.size() * 1500000 + 64);
  for (int i = 0; i < 1500000; ++i) spheres += one;
  spheres.back() = ']';
  text.insert(1, spheres + ",");
  const std::string path = dir_.write("spheres.json", text);
  ASSERT_GT(text.size(), std::size_t{64} << 20);
  expectBadInput(
      "plan " + path + " -o " + out_,
      {path + ": the file has " + std::to_string(text.size()) + " bytes of JSON", "at most 64 MiB"},
      out_);
}

// A free entry's bad input (CONTRACT section 7, issue 15): each is one line
// naming the scene and the key, exit 2, nothing written, for plan and batch.
TEST_F(CliMalformed, BadFreeEntryIsBadInput) {
  const auto with = [&](const nlohmann::json& start_keys) {
    auto scene = nlohmann::json::parse(cannula::test::readText(kExample));
    for (const auto& [k, v] : start_keys.items()) scene["start"][k] = v;
    return dir_.write("entry-" + std::to_string(count_++) + ".json", scene.dump());
  };
  dir_.write("broken.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\nendsolid x\n");
  const std::vector<std::pair<nlohmann::json, std::vector<std::string>>> cases = {
      {{{"region", {{"type", "cylinder"}, {"center", {10, 10, 0}}, {"radius", 1}}}},
       {"start.region.type: ", "unknown region type \"cylinder\""}},
      {{{"region", {{"type", "sphere"}, {"center", {10, 10, 0}}, {"radius", -1}}}},
       {"start.region.radius: ", "negative"}},
      {{{"region",
         {{"type", "disc"}, {"center", {10, 10, 0}}, {"normal", {0, 0, 1}}, {"radius", -2}}}},
       {"start.region.radius: ", "negative"}},
      {{{"region", {{"type", "points"}, {"points", nlohmann::json::array()}}}},
       {"start.region.points: ", "empty"}},
      {{{"region", {{"type", "mesh"}, {"file", "missing.stl"}}}},
       {"start.region.file: ", dir_.file("missing.stl")}},
      {{{"region", {{"type", "mesh"}, {"file", "broken.stl"}}}},
       {"start.region.file: ", dir_.file("broken.stl")}},
      {{{"direction_cone", 180}}, {"start.direction_cone: ", "outside [0, 180)"}},
      {{{"direction_cone", 270.5}}, {"start.direction_cone: ", "outside [0, 180)"}},
      {{{"direction_cone", -3}}, {"start.direction_cone: ", "outside [0, 180)"}},
      {{{"region", {{"type", "sphere"}, {"center", {0, 0, 0}}, {"radius", 1}}}},
       {"start.position: ", "outside start.region"}},
  };
  for (const auto& [keys, fragments] : cases) {
    const std::string scene = with(keys);
    std::vector<std::string> expected = fragments;
    expected.push_back(scene + ": ");
    expectBadInput("plan " + scene + " -o " + out_, expected, out_);
    expectBadInput("batch " + scene + " -o " + dir_.file("rows.jsonl"), expected,
                   dir_.file("rows.jsonl"));
  }
}

}  // namespace
