// End-to-end tests of `cannula entries` (issue 15 part 3): rows, their
// determinism across thread counts, their validity, the SVG and PLY
// pictures, --resume and bad inputs.
#include <assimp/scene.h>
#include <gtest/gtest.h>

#include <assimp/Importer.hpp>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cannula/evaluation/entry_map.h"
#include "cannula/evaluation/problem.h"
#include "cannula/planner/validation.h"
#include "test_util.h"
#include "xml_check.h"

namespace {

using Outcome = cannula::test::CliOutcome;
using nlohmann::json;

const std::string kWall = std::string(CANNULA_ASSETS_DIR) + "/free_entry/wall.json";
const std::string kTarget = "15,0,40";

Outcome runCli(const std::string& args) { return cannula::test::runCannula(args); }

std::vector<json> rowsOf(const std::string& path) {
  std::vector<json> rows;
  for (const std::string& l : cannula::test::splitLines(cannula::test::readText(path)))
    if (!l.empty()) rows.push_back(json::parse(l));
  return rows;
}

std::string entries(const std::string& out, int n, int threads, const std::string& extra = "") {
  return "entries " + kWall + " --target " + kTarget + " --candidates " + std::to_string(n) +
         " --threads " + std::to_string(threads) + " --quiet -o " + out + " " + extra;
}

class CliEntries : public ::testing::Test {
 protected:
  cannula::test::TempDir dir_;
};

TEST_F(CliEntries, RowsAreTheSameForAnyThreadCountAndSuccessesAreValid) {
  constexpr int kN = 24;
  const Outcome a = runCli(entries(dir_.file("one"), kN, 1));
  ASSERT_EQ(a.code, 0) << a.err;
  const Outcome b = runCli(entries(dir_.file("two.jsonl"), kN, 2));
  ASSERT_EQ(b.code, 0) << b.err;
  const std::vector<json> one = rowsOf(dir_.file("one.jsonl"));
  std::vector<json> two = rowsOf(dir_.file("two.jsonl"));
  ASSERT_EQ(one.size(), static_cast<std::size_t>(kN));
  ASSERT_EQ(two.size(), one.size());
  EXPECT_FALSE(std::filesystem::exists(dir_.file("one.jsonl.partial")));
  std::size_t successes = 0;
  for (std::size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i]["candidate"], i);
    json x = one[i], y = two[i];
    x.erase("time_s");
    y.erase("time_s");
    EXPECT_EQ(x, y) << "row " << i;
    successes += one[i]["status"] == "success";
  }
  // Behind the wall the nominal entry fails and some others work.
  EXPECT_EQ(one[0]["status"], "failed");
  EXPECT_EQ(one[0]["position"], json::array({0.0, 0.0, 0.0}));
  EXPECT_GT(successes, 0u);
  EXPECT_LT(successes, one.size());

  // Every success is a valid plan at its own entry.
  auto problem = cannula::evaluation::loadProblem(kWall);
  const auto& space = *problem->scene.planner.entry;
  std::size_t checked = 0, invalid_at_nominal = 0;
  for (const json& row : one) {
    if (row["status"] != "success") continue;
    const Eigen::Vector3d p(row["position"][0], row["position"][1], row["position"][2]);
    const Eigen::Vector3d d(row["direction"][0], row["direction"][1], row["direction"][2]);
    const cannula::planner::EntrySpace at = cannula::evaluation::candidateSpace(space, p);
    EXPECT_TRUE(at.contains({p, d}));
    const auto moved = problem->model.withBase(at.base({p, d}));
    ASSERT_NE(moved, nullptr);
    const std::vector<double> qv = row["q"];
    const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(qv.data(), qv.size());
    cannula::planner::ValidationOptions v;
    v.tolerance = problem->scene.planner.tolerance;
    v.clearance = problem->scene.clearance;
    v.entry = &at;
    const auto report =
        cannula::planner::validate(*moved, problem->obstacles, q, Eigen::Vector3d(15, 0, 40), v);
    EXPECT_TRUE(report.valid) << report.reason;
    // The same tubes from the nominal entry do not reach: the entry matters.
    cannula::planner::ValidationOptions nominal = v;
    nominal.entry = nullptr;
    invalid_at_nominal += !cannula::planner::validate(problem->model, problem->obstacles, q,
                                                      Eigen::Vector3d(15, 0, 40), nominal)
                               .valid;
    ++checked;
  }
  EXPECT_EQ(checked, successes);
  EXPECT_EQ(invalid_at_nominal, successes);

  // The SVG parses, has one mark per candidate and rings the cheapest success.
  const std::string svg = cannula::test::readText(dir_.file("one.svg"));
  std::string error;
  EXPECT_TRUE(cannula::test::expatParses(svg, &error)) << error;
  std::size_t best = one.size();
  for (std::size_t i = 0; i < one.size(); ++i)
    if (one[i]["status"] == "success" &&
        (best == one.size() || one[i]["cost"].get<double>() < one[best]["cost"].get<double>()))
      best = i;
  ASSERT_LT(best, one.size());
  EXPECT_NE(svg.find("<g id=\"best\">"), std::string::npos);
  EXPECT_NE(svg.find("best: #" + std::to_string(best) + ","), std::string::npos);
  std::size_t marks = 0;
  for (std::size_t at = 0; (at = svg.find("<title>candidate ", at)) != std::string::npos; ++at)
    ++marks;
  EXPECT_EQ(marks, one.size());

  // The PLY loads with per-vertex colours, some grey (failures), some not.
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(dir_.file("one.ply"), 0);
  ASSERT_NE(scene, nullptr) << importer.GetErrorString();
  ASSERT_GE(scene->mNumMeshes, 1u);
  const aiMesh* mesh = scene->mMeshes[0];
  ASSERT_TRUE(mesh->HasVertexColors(0));
  std::size_t grey = 0, coloured = 0;
  for (unsigned i = 0; i < mesh->mNumVertices; ++i) {
    const aiColor4D c = mesh->mColors[0][i];
    (std::abs(c.r - c.g) < 1e-3 && std::abs(c.g - c.b) < 1e-3) ? ++grey : ++coloured;
  }
  EXPECT_GT(grey, 0u);
  EXPECT_GT(coloured, 0u);
}

// The other region types: a ball, a point list and a mesh patch (a flat
// 40 mm square of 128 triangles around the nominal entry) each give a row
// per candidate inside their region, a chart that parses and a coloured PLY.
TEST_F(CliEntries, EveryRegionTypeGivesRowsInsideItAndBothPictures) {
  std::string stl = "solid patch\n";
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j) {
      const double x = -20 + 5.0 * i, y = -20 + 5.0 * j;
      const auto v = [](double a, double b) {
        return "vertex " + std::to_string(a) + " " + std::to_string(b) + " 0\n";
      };
      stl += "facet normal 0 0 1\nouter loop\n" + v(x, y) + v(x + 5, y) + v(x + 5, y + 5) +
             "endloop\nendfacet\n";
      stl += "facet normal 0 0 1\nouter loop\n" + v(x, y) + v(x + 5, y + 5) + v(x, y + 5) +
             "endloop\nendfacet\n";
    }
  dir_.write("patch.stl", stl + "endsolid patch\n");
  json points = json::array();
  for (double x : {-18.0, -9.0, 0.0, 9.0, 18.0})
    for (double y : {-9.0, 0.0, 9.0}) points.push_back({x, y, 0.0});
  const std::vector<std::pair<std::string, json>> regions = {
      {"sphere", {{"type", "sphere"}, {"center", {0, 0, 0}}, {"radius", 20}}},
      {"points", {{"type", "points"}, {"points", points}}},
      {"mesh", {{"type", "mesh"}, {"file", "patch.stl"}, {"units", "mm"}}}};
  for (const auto& [kind, region] : regions) {
    json scene = json::parse(cannula::test::readText(kWall));
    scene["start"]["region"] = region;
    const std::string path = dir_.write("wall-" + kind + ".json", scene.dump());
    const std::string out = dir_.file("map-" + kind);
    const Outcome r = runCli("entries " + path + " --target " + kTarget +
                             " --candidates 6 --threads 2 --quiet -o " + out);
    ASSERT_EQ(r.code, 0) << kind << "\n" << r.err;
    const std::vector<json> rows = rowsOf(out + ".jsonl");
    ASSERT_EQ(rows.size(), 6u) << kind;
    for (const json& row : rows) {
      const Eigen::Vector3d p(row["position"][0], row["position"][1], row["position"][2]);
      if (kind == "sphere") {
        EXPECT_LE(p.norm(), 20.0 + 1e-9) << kind;
      }
      if (kind == "mesh") {
        EXPECT_NEAR(p.z(), 0.0, 1e-9);
        EXPECT_LE(p.cwiseAbs().maxCoeff(), 20.0 + 1e-9);
      }
      if (kind == "points") {
        bool listed = false;
        for (const json& q : points)
          listed = listed || (p - Eigen::Vector3d(q[0], q[1], q[2])).norm() < 1e-9;
        EXPECT_TRUE(listed) << p.transpose();
      }
    }
    std::string error;
    EXPECT_TRUE(cannula::test::expatParses(cannula::test::readText(out + ".svg"), &error))
        << kind << ": " << error;
    Assimp::Importer importer;
    const aiScene* ply = importer.ReadFile(out + ".ply", 0);
    ASSERT_NE(ply, nullptr) << kind << ": " << importer.GetErrorString();
    ASSERT_GE(ply->mNumMeshes, 1u);
    EXPECT_TRUE(ply->mMeshes[0]->HasVertexColors(0)) << kind;
    EXPECT_GT(ply->mMeshes[0]->mNumFaces, 0u) << kind;
  }
}

TEST_F(CliEntries, ResumeKeepsRowsOfATruncatedPartialAndRefusesAnotherRun) {
  constexpr int kN = 10;
  const std::string out = dir_.file("map");
  ASSERT_EQ(runCli(entries(out, kN, 2)).code, 0);
  const std::string full = cannula::test::readText(out + ".jsonl");
  const auto lines = cannula::test::splitLines(full);
  ASSERT_EQ(lines.size(), static_cast<std::size_t>(kN));
  // An interrupted run: four whole rows and a torn fifth, no final file.
  std::string partial;
  for (int i = 0; i < 4; ++i) partial += lines[static_cast<std::size_t>(i)] + "\n";
  partial += lines[4].substr(0, lines[4].size() / 2);
  std::filesystem::remove(out + ".jsonl");
  dir_.write("map.jsonl.partial", partial);
  // A marker proves the kept rows are not re-planned: time_s of row 2 changed.
  json marked = json::parse(lines[2]);
  marked["time_s"] = 123.0;
  std::string with_marker;
  for (int i = 0; i < 4; ++i)
    with_marker += (i == 2 ? marked.dump() : lines[static_cast<std::size_t>(i)]) + "\n";
  with_marker += lines[4].substr(0, lines[4].size() / 2);
  dir_.write("map.jsonl.partial", with_marker);
  const Outcome r = runCli("entries " + kWall + " --target " + kTarget + " --candidates " +
                           std::to_string(kN) + " --threads 2 -o " + out + " --resume");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("6 candidates planned"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("4 kept"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("torn"), std::string::npos) << r.err;
  const std::vector<json> rows = rowsOf(out + ".jsonl");
  ASSERT_EQ(rows.size(), static_cast<std::size_t>(kN));
  EXPECT_EQ(rows[2]["time_s"], 123.0);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    json x = rows[i], y = json::parse(lines[i]);
    x.erase("time_s");
    y.erase("time_s");
    EXPECT_EQ(x, y) << "row " << i;
  }
  // Another target, another candidate count, another seed: refused.
  for (const std::string& other : {std::string("--target 15,0,41 --candidates 10"),
                                   std::string("--target 15,0,40 --candidates 11"),
                                   std::string("--target 15,0,40 --candidates 10 --seed 9")}) {
    const Outcome w = runCli("entries " + kWall + " " + other + " -o " + out + " --resume --quiet");
    EXPECT_EQ(w.code, 2) << other;
    EXPECT_EQ(cannula::test::splitLines(w.err).size(), 1u) << w.err;
    EXPECT_NE(w.err.find("another run"), std::string::npos) << w.err;
  }
}

TEST_F(CliEntries, BadInputIsOneLineAndExitTwo) {
  // A scene without start.region.
  std::string text = cannula::test::readText(kWall);
  const auto at = text.find("\"region\"");
  ASSERT_NE(at, std::string::npos);
  const auto end = text.find("}, ", at);
  text.erase(at, end + 3 - at);
  dir_.write("noregion.json", text);
  const Outcome a = runCli("entries " + dir_.file("noregion.json") + " --target " + kTarget +
                           " -o " + dir_.file("m"));
  EXPECT_EQ(a.code, 2);
  EXPECT_EQ(cannula::test::splitLines(a.err).size(), 1u) << a.err;
  EXPECT_NE(a.err.find("noregion.json"), std::string::npos) << a.err;
  EXPECT_NE(a.err.find("start.region"), std::string::npos) << a.err;

  for (const std::string& bad :
       {std::string("--candidates 0 -o ") + dir_.file("m"), std::string("-o ") + dir_.file("m.svg"),
        std::string("-o ") + dir_.file("") + "/",
        std::string("--target 1,2 -o ") + dir_.file("m")}) {
    const Outcome r = runCli("entries " + kWall + " --target " + kTarget + " " + bad);
    EXPECT_EQ(r.code, 2) << bad;
    EXPECT_EQ(cannula::test::splitLines(r.err).size(), 1u) << bad << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir_.file("m.jsonl"))) << bad;
  }
}

}  // namespace
