// End-to-end tests of `cannula batch`, `cannula generate paper` and
// `cannula report`: exit codes, outputs, one-line errors (CONTRACT section 5).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_util.h"

namespace {

using Outcome = cannula::test::CliOutcome;

Outcome runCli(const std::string& args) { return cannula::test::runCannula(args); }

std::vector<std::string> lines(const std::string& s) { return cannula::test::splitLines(s); }

// Three generated paper-protocol environments of 2 targets, restarts cut to
// 1 to keep the test fast.
class CliBatch : public ::testing::Test {
 protected:
  void SetUp() override {
    const Outcome g = runCli("generate paper --seed 4 --targets 2 --environments 3 --quiet -o " +
                             dir_.file("scenes"));
    ASSERT_EQ(g.code, 0) << g.err;
    for (const char* env : {"a", "b", "c"}) {
      const std::string path = dir_.file(std::string("scenes/paper-") + env + ".json");
      std::string text = cannula::test::readText(path);
      const auto at = text.find("\"restarts\":10");
      ASSERT_NE(at, std::string::npos);
      text.replace(at, 13, "\"restarts\":1");
      dir_.write(std::string("scenes/paper-") + env + ".json", text);
    }
    manifest_ = dir_.file("scenes/manifest.txt");
  }
  cannula::test::TempDir dir_;
  std::string manifest_;
};

TEST_F(CliBatch, ManifestRunWritesOneRowPerTargetAndAReport) {
  const std::string out = dir_.file("results.jsonl");
  const Outcome r = runCli("batch --manifest " + manifest_ + " -o " + out + " --threads 2");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto rows = lines(cannula::test::readText(out));
  ASSERT_EQ(rows.size(), 6u);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto j = nlohmann::json::parse(rows[i]);
    EXPECT_EQ(j["job"], i);
    EXPECT_EQ(j["scene"], dir_.file(std::string("scenes/paper-") + char('a' + i / 2) + ".json"));
    EXPECT_TRUE(j["status"] == "success" || j["status"] == "failed");
  }
  // Not a terminal: plain progress lines and a summary.
  EXPECT_NE(r.err.find("cannula batch: 6/6 targets"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("6 targets planned"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find('\r'), std::string::npos);

  const Outcome rep = runCli("report " + out + " -o " + dir_.file("report"));
  ASSERT_EQ(rep.code, 0) << rep.err;
  EXPECT_NE(rep.out.find("paper-a"), std::string::npos) << rep.out;
  for (const char* f : {"report/report.md", "report/report.csv", "report/report-times.svg"})
    EXPECT_TRUE(std::filesystem::exists(dir_.file(f))) << f;
}

TEST_F(CliBatch, ScenesOnTheCommandLineToStdoutQuietly) {
  const Outcome r = runCli("batch " + dir_.file("scenes/paper-b.json") + " " +
                           dir_.file("scenes/paper-a.json") + " --quiet --threads 1");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  const auto rows = lines(r.out);
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(nlohmann::json::parse(rows[0])["scene"], dir_.file("scenes/paper-b.json"));
  EXPECT_EQ(nlohmann::json::parse(rows[3])["job"], 3);
}

TEST_F(CliBatch, ShardAndResumeMerge) {
  const std::string s0 = dir_.file("s0.jsonl"), s1 = dir_.file("s1.jsonl");
  EXPECT_EQ(runCli("batch --manifest " + manifest_ + " --shard 0/2 -q -o " + s0).code, 0);
  EXPECT_EQ(runCli("batch --manifest " + manifest_ + " --shard 1/2 -q -o " + s1).code, 0);
  EXPECT_EQ(lines(cannula::test::readText(s0)).size(), 3u);
  EXPECT_EQ(lines(cannula::test::readText(s1)).size(), 3u);
  const std::string merged =
      dir_.write("merged.jsonl", cannula::test::readText(s1) + cannula::test::readText(s0));
  const Outcome r = runCli("batch --manifest " + manifest_ + " --resume -o " + merged);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("0 targets planned"), std::string::npos) << r.err;
  const auto rows = lines(cannula::test::readText(merged));
  ASSERT_EQ(rows.size(), 6u);
  for (std::size_t i = 0; i < rows.size(); ++i) EXPECT_EQ(nlohmann::json::parse(rows[i])["job"], i);
}

// Rows record the planner settings they were planned with; --resume with
// other flags is refused (exit 2, the files untouched) instead of mixing rows.
TEST_F(CliBatch, ResumeWithOtherPlannerFlagsIsRefused) {
  const std::string out = dir_.file("r.jsonl");
  ASSERT_EQ(runCli("batch --manifest " + manifest_ + " --shard 0/2 --seed 5 -q -o " + out).code, 0);
  const std::string text = cannula::test::readText(out);
  const auto rows = lines(text);
  ASSERT_EQ(rows.size(), 3u);
  const auto flags = nlohmann::json::parse(rows[0])["planner"];
  EXPECT_EQ(flags["seed"], 5);
  EXPECT_EQ(flags["method"], "paper");
  EXPECT_EQ(flags["time_limit"], 0.0);
  EXPECT_EQ(flags["max_restarts"], 0);
  EXPECT_EQ(flags["overrides"], nlohmann::json::array({"seed"}));

  for (const std::string& other :
       {std::string(" --seed 6"), std::string(""), std::string(" --seed 5 --time-limit 9"),
        std::string(" --seed 5 --max-restarts 4")}) {
    const Outcome r =
        runCli("batch --manifest " + manifest_ + " --shard 0/2 --resume -o " + out + other);
    EXPECT_EQ(r.code, 2) << other << "\n" << r.err;
    EXPECT_EQ(lines(r.err).size(), 1u) << r.err;
    EXPECT_NE(r.err.find("r.jsonl: row 1: planner: planned with other planner settings"),
              std::string::npos)
        << r.err;
    EXPECT_EQ(cannula::test::readText(out), text) << other;
    EXPECT_FALSE(std::filesystem::exists(out + ".partial")) << other;
  }
  // The same settings resume, with or without the flag that set them.
  const Outcome same =
      runCli("batch --manifest " + manifest_ + " --shard 0/2 --seed 5 --resume -o " + out);
  EXPECT_EQ(same.code, 0) << same.err;
  EXPECT_NE(same.err.find("3 kept from an earlier run"), std::string::npos) << same.err;

  // A row without its settings (an older cannula's) cannot be told apart.
  std::string stripped;
  for (const std::string& row : rows) {
    auto j = nlohmann::json::parse(row);
    j.erase("planner");
    stripped += j.dump() + "\n";
  }
  const std::string old = dir_.write("old.jsonl", stripped);
  const Outcome r =
      runCli("batch --manifest " + manifest_ + " --shard 0/2 --seed 5 --resume -o " + old);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("planner: missing"), std::string::npos) << r.err;
  EXPECT_EQ(cannula::test::readText(old), stripped);
}

TEST_F(CliBatch, BadInputExitsTwoWithOneLineAndNoOutput) {
  const std::string out = dir_.file("never.jsonl");
  const std::string broken = dir_.write("broken.txt", "scenes/paper-a.json\nscenes/missing.json\n");
  struct Case {
    std::string args;
    std::string says;
  };
  const std::vector<Case> cases = {
      {"batch --manifest " + broken, "broken.txt: line 2"},
      {"batch --manifest " + manifest_ + " --shard 3/2", "--shard"},
      {"batch --manifest " + manifest_ + " --shard 0/0", "--shard"},
      {"batch --manifest " + manifest_ + " --shard 1", "--shard"},
      {"batch --manifest " + manifest_ + " --threads 0", "--threads"},
      {"batch --manifest " + manifest_ + " --threads two", "--threads"},
      {"batch --manifest " + manifest_ + " --time-limit -1", "--time-limit"},
      {"batch --manifest " + manifest_ + " " + dir_.file("scenes/paper-a.json"), "not both"},
      {"batch", "not both"},
      {"batch --manifest " + manifest_ + " --resume -o -", "--resume"},
      {"report " + dir_.file("nothing.jsonl"), "nothing.jsonl"},
  };
  for (const Case& c : cases) {
    const bool has_output = c.args.find(" -o ") != std::string::npos;
    const Outcome r = runCli(c.args + (has_output ? "" : " -o " + out));
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.err;
    EXPECT_EQ(lines(r.err).size(), 1u) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.says), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_FALSE(std::filesystem::exists(out)) << c.args;
    EXPECT_FALSE(std::filesystem::exists(out + ".partial")) << c.args;
  }
}

TEST_F(CliBatch, ReportRejectsATornFileAndDuplicates) {
  const std::string out = dir_.file("r.jsonl");
  ASSERT_EQ(runCli("batch " + dir_.file("scenes/paper-a.json") + " -q -o " + out).code, 0);
  const std::string text = cannula::test::readText(out);
  const std::string torn = dir_.write("torn.jsonl", text.substr(0, text.size() - 20));
  Outcome r = runCli("report " + torn);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("torn.jsonl:2"), std::string::npos) << r.err;
  r = runCli("report " + out + " " + out);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("two rows"), std::string::npos) << r.err;
}

TEST(CliGenerate, SameSeedSameFiles) {
  cannula::test::TempDir dir;
  ASSERT_EQ(runCli("generate paper --seed 9 --targets 5 -q -o " + dir.file("a")).code, 0);
  ASSERT_EQ(runCli("generate paper --seed 9 --targets 5 -q -o " + dir.file("b")).code, 0);
  for (const char* f : {"paper-a.json", "paper-e.json", "manifest.txt"})
    EXPECT_EQ(cannula::test::readText(dir.file(std::string("a/") + f)),
              cannula::test::readText(dir.file(std::string("b/") + f)))
        << f;
  EXPECT_EQ(runCli("generate paper --seed 9 --environments 27 -o " + dir.file("c")).code, 2);
  EXPECT_EQ(runCli("generate paper --seed 9").code, 2);  // -o required
}

}  // namespace
