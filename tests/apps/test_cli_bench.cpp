// End-to-end tests of `cannula bench`: a tiny run (1 environment, 2
// targets) whose table is self-consistent and matches its --json file, and
// bad options (one line on stderr, exit 2, nothing on stdout or on disk).
// No test depends on a time value.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_util.h"

namespace {

using Outcome = cannula::test::CliOutcome;

Outcome runCli(const std::string& args) { return cannula::test::runCannula(args); }

std::vector<std::string> lines(const std::string& s) { return cannula::test::splitLines(s); }

std::vector<std::string> words(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream in(line);
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

// The printed 4-significant-digit values, so quotients agree to ~1e-3.
constexpr double kPrinted = 2e-3;

class CliBench : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new cannula::test::TempDir;
    json_path_ = dir_->file("bench.json");
    run_ = new Outcome(
        runCli("bench --seed 2 --environments 1 --targets 2 --method sqp --json " + json_path_));
  }
  static void TearDownTestSuite() {
    delete run_;
    delete dir_;
  }
  static cannula::test::TempDir* dir_;
  static std::string json_path_;
  static Outcome* run_;
};
cannula::test::TempDir* CliBench::dir_ = nullptr;
std::string CliBench::json_path_;
Outcome* CliBench::run_ = nullptr;

TEST_F(CliBench, TableIsConsistentAndMatchesTheJson) {
  ASSERT_EQ(run_->code, 0) << run_->err;
  // Table rows: method targets success rate_% limit median_ms mean_ms median_cost.
  std::map<std::string, std::vector<std::string>> rows;
  std::vector<std::string> ratio;
  for (const std::string& l : lines(run_->out)) {
    const std::vector<std::string> w = words(l);
    if (w.size() == 8 && (w[0] == "sqp" || w[0] == "paper" || w[0] == "sqp-exhaustive"))
      rows[w[0]] = w;
    if (l.rfind("ratio sqp / paper:", 0) == 0) ratio = w;
  }
  ASSERT_EQ(rows.size(), 3u) << run_->out;
  ASSERT_EQ(ratio.size(), 13u)
      << run_->out;  // ratio sqp / paper: median time X, mean time Y, median cost Z
  for (const auto& [method, w] : rows) {
    EXPECT_EQ(w[1], "2") << method;
    const int successes = std::stoi(w[2]);
    EXPECT_GE(successes, 0);
    EXPECT_LE(successes, 2);
    EXPECT_NEAR(std::stod(w[3]), 100.0 * successes / 2.0, 0.05);
    EXPECT_EQ(w[4], "0");  // a 60 s limit is not reached on the protocol
  }
  auto value = [](const std::string& s) { return std::stod(s.substr(0, s.find(','))); };
  EXPECT_NEAR(value(ratio[6]), std::stod(rows["sqp"][5]) / std::stod(rows["paper"][5]),
              kPrinted * value(ratio[6]));
  EXPECT_NEAR(value(ratio[9]), std::stod(rows["sqp"][6]) / std::stod(rows["paper"][6]),
              kPrinted * value(ratio[9]));
  if (rows["sqp"][7] != "-" && rows["paper"][7] != "-") {
    EXPECT_NEAR(value(ratio[12]), std::stod(rows["sqp"][7]) / std::stod(rows["paper"][7]),
                kPrinted * value(ratio[12]));
  }

  const nlohmann::json j = nlohmann::json::parse(cannula::test::readText(json_path_));
  EXPECT_EQ(j["default_method"], "sqp");
  EXPECT_EQ(j["threads_per_target"], 1);
  ASSERT_EQ(j["groups"].size(), 1u);
  const auto& g = j["groups"][0];
  EXPECT_EQ(g["kind"], "protocol");
  ASSERT_EQ(g["methods"].size(), 3u);
  for (const auto& m : g["methods"]) {
    const std::vector<std::string>& w = rows[m["method"].get<std::string>()];
    const auto& s = m["stats"];
    EXPECT_EQ(s["targets"].get<int>(), std::stoi(w[1]));
    EXPECT_EQ(s["successes"].get<int>(), std::stoi(w[2]));
    int successes = 0;
    double lo = INFINITY, hi = -INFINITY;
    for (const auto& t : m["targets"]) {
      successes += t["success"].get<bool>() ? 1 : 0;
      lo = std::min(lo, t["time_ms"].get<double>());
      hi = std::max(hi, t["time_ms"].get<double>());
    }
    EXPECT_EQ(successes, s["successes"].get<int>());
    const double median = s["median_ms"];
    EXPECT_GE(median, lo);
    EXPECT_LE(median, hi);
    EXPECT_NEAR(median, std::stod(w[5]), kPrinted * median);
    EXPECT_NEAR(s["mean_ms"].get<double>(), std::stod(w[6]), kPrinted * median);
    ASSERT_EQ(m["setup_s"].size(), 1u);
  }
  EXPECT_NEAR(g["ratio"]["median_time"].get<double>(), value(ratio[6]), kPrinted * value(ratio[6]));
  EXPECT_NEAR(g["ratio"]["mean_time"].get<double>(), value(ratio[9]), kPrinted * value(ratio[9]));
}

// The quality line and JSON: per-target cost ratios sqp / sqp-exhaustive,
// recomputed here from the JSON's per-target costs.
TEST_F(CliBench, QualityRatiosAgreeWithThePerTargetCosts) {
  ASSERT_EQ(run_->code, 0) << run_->err;
  std::string line;
  for (const std::string& l : lines(run_->out))
    if (l.rfind("quality sqp / sqp-exhaustive", 0) == 0) line = l;
  ASSERT_FALSE(line.empty()) << run_->out;
  const nlohmann::json j = nlohmann::json::parse(cannula::test::readText(json_path_));
  const auto& g = j["groups"][0];
  std::map<std::string, const nlohmann::json*> by;
  for (const auto& m : g["methods"]) by[m["method"].get<std::string>()] = &m;
  ASSERT_EQ(by.count("sqp-exhaustive"), 1u);
  std::vector<double> ratios, mine_costs, ref_costs;
  const auto& mine = (*by["sqp"])["targets"];
  const auto& ref = (*by["sqp-exhaustive"])["targets"];
  ASSERT_EQ(mine.size(), ref.size());
  for (std::size_t i = 0; i < ref.size(); ++i)
    if (mine[i]["success"].get<bool>() && ref[i]["success"].get<bool>()) {
      ratios.push_back(mine[i]["cost"].get<double>() / ref[i]["cost"].get<double>());
      mine_costs.push_back(mine[i]["cost"].get<double>());
      ref_costs.push_back(ref[i]["cost"].get<double>());
    }
  ASSERT_FALSE(ratios.empty());
  const auto& q = g["quality"];
  EXPECT_EQ(q["paired"].get<std::size_t>(), ratios.size());
  EXPECT_DOUBLE_EQ(q["worst_ratio"].get<double>(), *std::max_element(ratios.begin(), ratios.end()));
  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.size() % 2 == 1 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
  };
  EXPECT_NEAR(q["median_ratio"].get<double>(), median(ratios), 1e-12);
  EXPECT_NEAR(q["median_cost_ratio"].get<double>(), median(mine_costs) / median(ref_costs), 1e-12);
  EXPECT_NE(line.find("both valid on " + std::to_string(ratios.size())), std::string::npos) << line;
}

TEST_F(CliBench, ProgressGoesToStderr) {
  ASSERT_EQ(run_->code, 0);
  EXPECT_NE(run_->err.find("cannula bench: paper protocol, seed 2: paper-a, paper:"),
            std::string::npos)
      << run_->err;
  EXPECT_EQ(run_->out.find("cannula bench: paper protocol"), std::string::npos);
}

TEST(CliBenchBadInput, OneLineAndExit2) {
  cannula::test::TempDir dir;
  const std::string json = dir.file("out.json");
  for (const std::string& args :
       {std::string("bench --environments 0"), std::string("bench --targets none"),
        std::string("bench --method gradient"), std::string("bench --paper-time-limit -1"),
        std::string("bench --no-protocol"), std::string("bench --frobnicate"),
        "bench --anatomy " + dir.file("missing.json") + " --json " + json,
        "bench --targets 1 --json " + dir.file("no/such/folder/out.json"),
        std::string("bench --scaling-environments 30 --scaling")}) {
    const Outcome r = runCli(args);
    EXPECT_EQ(r.code, 2) << args;
    EXPECT_EQ(lines(r.err).size(), 1u) << args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("cannula: ", 0), 0u) << args << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << args;
    EXPECT_FALSE(std::filesystem::exists(json)) << args;
  }
}

TEST(CliBenchBadInput, AnatomySceneWithoutTargets) {
  cannula::test::TempDir dir;
  const std::string scene = dir.write("lonely.json", R"({
    "name": "lonely", "units": "cm",
    "robot": {"tubes": [{"name": "a", "radius_of_curvature": 5.0, "max_length": 10.0}]},
    "start": {"position": [0, 0, 0], "direction": [0, 0, 1], "reference": [1, 0, 0]},
    "obstacles": []
  })");
  const Outcome r = runCli("bench --no-protocol --anatomy " + scene);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(lines(r.err).size(), 1u) << r.err;
  EXPECT_NE(r.err.find("targets"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
}

TEST(CliBenchModels, ComparePhysicalAndCircularOnTheProtocol) {
  cannula::test::TempDir dir;
  const std::string json = dir.file("models.json");
  const Outcome r = runCli(
      "bench --no-protocol --models --environments 1 --targets 3 "
      "--models-cosserat-targets 1 --models-cosserat-time-limit 1 --json " +
      json);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("== models"), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(cannula::test::readText(json));
  ASSERT_EQ(j["groups"].size(), 3u);
  EXPECT_EQ(j["groups"][0]["kind"], "models");
  EXPECT_EQ(j["groups"][0]["model"], "circular");
  EXPECT_EQ(j["groups"][1]["model"], "bending");
  EXPECT_EQ(j["groups"][2]["model"], "cosserat");
  EXPECT_EQ(j["groups"][1]["replay_miss"].size(), 3u);
  EXPECT_EQ(j["groups"][2]["replay_miss"].size(), 3u);            // every circular plan replayed
  EXPECT_EQ(j["groups"][2]["methods"][0]["targets"].size(), 1u);  // --models-cosserat-targets
  // Each success of the physical model rechecked from the JSON's numbers:
  // targets, and the stats agree with the per-target rows.
  std::size_t ok = 0;
  for (const auto& t : j["groups"][1]["methods"][0]["targets"]) ok += t["success"].get<bool>();
  EXPECT_EQ(j["groups"][1]["methods"][0]["stats"]["successes"].get<std::size_t>(), ok);
}

TEST(CliGenerate, PaperModelBendingWritesThePhysicalVariant) {
  cannula::test::TempDir dir;
  ASSERT_EQ(
      runCli("generate paper --model bending --targets 2 --environments 1 -q -o " + dir.file("p"))
          .code,
      0);
  const auto scene = nlohmann::json::parse(cannula::test::readText(dir.file("p/paper-a.json")));
  EXPECT_EQ(scene["robot"]["model"], "bending");
  EXPECT_EQ(scene["robot"]["tubes"].size(), 3u);
  const Outcome bad = runCli("generate paper --model rigid -q -o " + dir.file("q"));
  EXPECT_EQ(bad.code, 2);
}

}  // namespace
