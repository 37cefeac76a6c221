// Batch planning: determinism across thread counts, shards, resume, manifests.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cannula/core/error.h"
#include "cannula/evaluation/batch.h"
#include "cannula/io/results.h"
#include "evaluation/batch_steps.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::evaluation {
namespace {

// Two small scenes (restarts 3 keeps this fast): 3 + 2 targets, the last one
// unreachable (behind the start), so rows of both statuses appear.
std::string sceneJson(const std::string& name, const std::string& targets) {
  return R"({"name": ")" + name + R"(", "units": "cm",
  "robot": {"tubes": [{"radius_of_curvature": 10, "max_length": 20},
                      {"radius_of_curvature": 5, "max_length": 20},
                      {"radius_of_curvature": 2, "max_length": 20}]},
  "start": {"position": [10, 10, 0], "direction": [0, 0, 1], "reference": [1, 0, 0]},
  "obstacles": [{"type": "sphere", "center": [10, 10.5, 6], "radius": 1.6},
                {"type": "sphere", "center": [13.5, 8, 9], "radius": 2.0}],
  "targets": )" +
         targets + R"(,
  "planner": {"restarts": 3, "seed": 7}})";
}

class BatchTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    dir_->write("one.json", sceneJson("one", "[[11, 9, 14], [9, 11, 13], [12, 11.5, 9.5]]"));
    std::filesystem::create_directories(dir_->path() / "sub");
    dir_->write("sub/two.json", sceneJson("two", "[[8.5, 9, 11], [-30, 10, -40]]"));
    dir_->write("manifest.txt", "# test manifest\none.json\n\n  sub/two.json  \n");
    full_ = new std::vector<std::string>(run({}, "full.jsonl"));
  }
  static void TearDownTestSuite() {
    delete full_;
    delete dir_;
  }

  static std::vector<BatchScene> scenes() { return loadManifestScenes(dir_->file("manifest.txt")); }

  // Runs into `file` and returns its lines.
  static std::vector<std::string> run(BatchOptions options, const std::string& file,
                                      BatchSummary* summary = nullptr) {
    options.output = dir_->file(file);
    const BatchSummary s = runBatch(scenes(), options);
    if (summary) *summary = s;
    return lines(options.output);
  }
  static std::vector<std::string> lines(const std::string& path) {
    std::vector<std::string> out;
    std::ifstream in(path);
    for (std::string l; std::getline(in, l);) out.push_back(l);
    return out;
  }
  // A row without its timing, which is the one thing allowed to differ.
  static std::string withoutTime(const std::string& line) {
    nlohmann::json j = nlohmann::json::parse(line);
    j.erase("time_s");
    return j.dump();
  }
  static std::vector<std::string> withoutTimes(const std::vector<std::string>& rows) {
    std::vector<std::string> out;
    for (const std::string& r : rows) out.push_back(withoutTime(r));
    return out;
  }

  static test::TempDir* dir_;
  static std::vector<std::string>* full_;
};
test::TempDir* BatchTest::dir_ = nullptr;
std::vector<std::string>* BatchTest::full_ = nullptr;

TEST_F(BatchTest, FullRunHasOneRowPerTargetInJobOrder) {
  ASSERT_EQ(full_->size(), 5u);
  for (std::size_t i = 0; i < full_->size(); ++i) {
    const auto j = nlohmann::json::parse((*full_)[i]);
    EXPECT_EQ(j["job"], i);
    EXPECT_EQ(j["target_index"], i < 3 ? i : i - 3);
    EXPECT_EQ(j["scene"], dir_->file(i < 3 ? "one.json" : "sub/two.json"));
  }
  int successes = 0;
  for (std::size_t i = 0; i < 4; ++i)
    successes += nlohmann::json::parse((*full_)[i])["status"] == "success";
  EXPECT_GT(successes, 0);
  EXPECT_EQ(nlohmann::json::parse((*full_)[4])["status"], "failed");
  EXPECT_FALSE(std::filesystem::exists(dir_->file("full.jsonl.partial")));
}

TEST_F(BatchTest, ThreadCountDoesNotChangeRows) {
  BatchOptions one, two;
  one.threads = 1;
  two.threads = 2;
  BatchSummary s2;
  const auto rows1 = run(one, "t1.jsonl");
  const auto rows2 = run(two, "t2.jsonl", &s2);
  EXPECT_EQ(s2.threads, 2u);
  EXPECT_EQ(withoutTimes(rows1), withoutTimes(rows2));
  EXPECT_EQ(withoutTimes(rows1), withoutTimes(*full_));
}

TEST_F(BatchTest, ShardsTogetherHoldExactlyTheRowsOfOneRun) {
  std::vector<std::string> pieces;
  std::size_t total = 0;
  for (std::size_t i = 0; i < 3; ++i) {
    BatchOptions o;
    o.shard = Shard{i, 3};
    BatchSummary s;
    const auto rows = run(o, "shard" + std::to_string(i) + ".jsonl", &s);
    EXPECT_EQ(s.jobs, 5u);
    EXPECT_EQ(s.in_shard, rows.size());
    total += rows.size();
    for (const auto& r : rows) {
      EXPECT_EQ(nlohmann::json::parse(r)["job"].get<std::size_t>() % 3, i);
      pieces.push_back(withoutTime(r));
    }
  }
  EXPECT_EQ(total, full_->size());
  auto whole = withoutTimes(*full_);
  std::sort(pieces.begin(), pieces.end());
  std::sort(whole.begin(), whole.end());
  EXPECT_EQ(pieces, whole);
}

TEST_F(BatchTest, ResumeAfterATornLineGivesTheFullRun) {
  // An interrupted run: two whole rows and half of the third in OUT.partial.
  const std::string torn = (*full_)[2].substr(0, (*full_)[2].size() / 2);
  dir_->write("resumed.jsonl.partial", (*full_)[0] + "\n" + (*full_)[1] + "\n" + torn);
  BatchOptions o;
  o.resume = true;
  BatchSummary s;
  const auto rows = run(o, "resumed.jsonl", &s);
  EXPECT_TRUE(s.dropped_torn_line);
  EXPECT_EQ(s.resumed, 2u);
  EXPECT_EQ(s.planned, 3u);
  EXPECT_EQ(rows[0], (*full_)[0]);  // kept verbatim
  EXPECT_EQ(withoutTimes(rows), withoutTimes(*full_));
  EXPECT_FALSE(std::filesystem::exists(dir_->file("resumed.jsonl.partial")));

  // Resuming a finished run plans nothing and keeps the file.
  const auto again = run(o, "resumed.jsonl", &s);
  EXPECT_EQ(s.planned, 0u);
  EXPECT_EQ(again, rows);
}

TEST_F(BatchTest, ResumeMergesConcatenatedShardsIntoJobOrder) {
  std::string merged;
  for (std::size_t i = 0; i < 2; ++i) {  // shard 2/3 is "lost": resume plans it
    BatchOptions o;
    o.shard = Shard{i, 3};
    for (const auto& r : run(o, "m" + std::to_string(i) + ".jsonl")) merged += r + "\n";
  }
  dir_->write("merged.jsonl", merged);
  BatchOptions o;
  o.resume = true;
  BatchSummary s;
  const auto rows = run(o, "merged.jsonl", &s);
  EXPECT_EQ(s.planned, 1u);  // job 2 (shard 2/3 holds jobs 2)
  EXPECT_EQ(withoutTimes(rows), withoutTimes(*full_));
}

TEST_F(BatchTest, ResumeRejectsRowsOfAnotherRun) {
  // A row claiming job 0 for a different target index.
  nlohmann::json j = nlohmann::json::parse((*full_)[3]);
  j["job"] = 0;
  dir_->write("foreign.jsonl.partial", j.dump() + "\n");
  BatchOptions o;
  o.resume = true;
  o.output = dir_->file("foreign.jsonl");
  EXPECT_THROW(runBatch(scenes(), o), InputError);
  // A row outside the shard.
  dir_->write("other-shard.jsonl.partial", (*full_)[1] + "\n");
  o.output = dir_->file("other-shard.jsonl");
  o.shard = Shard{0, 2};
  EXPECT_THROW(runBatch(scenes(), o), InputError);
  o.output.clear();  // resume needs a file
  EXPECT_THROW(runBatch(scenes(), o), InputError);
}

TEST_F(BatchTest, TimeLimitMakesFailedRowsWithAReason) {
  BatchOptions o;
  o.time_limit = 1e-9;
  o.threads = 2;
  for (const auto& r : run(o, "limited.jsonl")) {
    const auto j = nlohmann::json::parse(r);
    EXPECT_EQ(j["status"], "failed") << r;
    EXPECT_NE(j["reason"].get<std::string>().find("time limit"), std::string::npos) << r;
  }
}

TEST(Shard, ParsesAndRejects) {
  const Shard s = Shard::parse("1/3");
  EXPECT_EQ(s.index, 1u);
  EXPECT_EQ(s.count, 3u);
  EXPECT_TRUE(s.contains(4));
  EXPECT_FALSE(s.contains(5));
  EXPECT_EQ(Shard::parse("0/1").count, 1u);
  for (const char* bad : {"3/2", "2/2", "0/0", "1", "", "a/b", "-1/2", "1/-2", "1/2/3", "1.0/2"})
    EXPECT_THROW(Shard::parse(bad), InputError) << bad;
}

TEST(Manifest, PathsAreRelativeToTheManifest) {
  test::TempDir dir;
  std::filesystem::create_directories(dir.path() / "lists");
  const std::string m =
      dir.write("lists/m.txt", "# comment\n../a.json\n\n  b/c.json\r\n/abs/d.json\n");
  const auto paths = readManifest(m);
  ASSERT_EQ(paths.size(), 3u);
  EXPECT_EQ(paths[0], dir.file("a.json"));
  EXPECT_EQ(paths[1], dir.file("lists/b/c.json"));
  EXPECT_EQ(paths[2], "/abs/d.json");
  EXPECT_THROW(readManifest(dir.write("empty.txt", "# nothing\n\n")), InputError);
  EXPECT_THROW(readManifest(dir.file("missing.txt")), InputError);
}

TEST(Manifest, ASceneWithoutTargetsIsBadInput) {
  test::TempDir dir;
  const std::string scene = dir.write("none.json", sceneJson("none", "[]"));
  EXPECT_THROW(loadBatchScenes({scene}), InputError);
  EXPECT_THROW(loadBatchScenes({}), InputError);
}

TEST(Manifest, AMissingSceneNamesTheManifestLine) {
  test::TempDir dir;
  const std::string m = dir.write("m.txt", "\nnot-there.json\n");
  try {
    loadManifestScenes(m);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(m + ": line 2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not-there.json"), std::string::npos) << e.what();
  }
}

// A batch plans as the scene's own planner does, distance fields included
// (a planner built with other options must keep the problem's stand-ins).
TEST(BatchMesh, RowsMatchTheScenesOwnPlannerWithDistanceFields) {
  test::TempDir dir;
  test::writeStl(dir.file("box.stl"),
                 test::boxMesh(Eigen::Vector3d(9.0, 9.5, 5.0), Eigen::Vector3d(11.0, 11.5, 7.0)),
                 true);
  dir.write("mesh.json", R"({"name": "mesh", "units": "cm",
  "robot": {"tubes": [{"radius_of_curvature": 10, "max_length": 20},
                      {"radius_of_curvature": 5, "max_length": 20},
                      {"radius_of_curvature": 2, "max_length": 20}]},
  "start": {"position": [10, 10, 0], "direction": [0, 0, 1], "reference": [1, 0, 0]},
  "obstacles": [{"type": "mesh", "file": "box.stl", "units": "cm"}],
  "targets": [[11, 9, 14], [9, 11, 13]],
  "planner": {"restarts": 4, "seed": 3, "field_cell": 0.2}})");
  std::vector<BatchScene> scenes = loadBatchScenes({dir.file("mesh.json")});
  ASSERT_EQ(scenes[0].problem->fields.size(), 1u);
  BatchOptions options;
  options.threads = 1;
  options.output = dir.file("rows.jsonl");
  runBatch(scenes, options);
  const io::ResultsFile rows = io::readResults(options.output, false);
  ASSERT_EQ(rows.rows.size(), 2u);
  for (const io::ResultRow& row : rows.rows) {
    const planner::PlanResult plan = scenes[0].problem->planner.plan(row.target);
    const auto j = nlohmann::json::parse(row.line);
    EXPECT_EQ(j["evaluations"].get<long>(), plan.evaluations) << row.line;
    EXPECT_NEAR(row.cost, plan.cost, 1e-9 * std::abs(plan.cost)) << row.line;
    EXPECT_EQ(row.success, plan.success());
  }
}

}  // namespace
}  // namespace cannula::evaluation

namespace cannula::evaluation::detail {
namespace {

// --- runBatch's steps on their own (src/evaluation/batch_steps.h) -----------

std::vector<BatchJob> jobs(std::initializer_list<std::size_t> ids) {
  std::vector<BatchJob> out;
  for (std::size_t id : ids) out.push_back({id, 0, id, Eigen::Vector3d::Zero()});
  return out;
}

TEST(BatchSteps, JobsToDoSkipsTheKeptRowsInJobOrder) {
  Resumed resumed;
  resumed.rows = {{1, "r1"}, {4, "r4"}, {9, "not in this shard"}};
  std::vector<std::size_t> left;
  for (const BatchJob& j : jobsToDo(jobs({0, 1, 2, 4, 5}), resumed)) left.push_back(j.job);
  EXPECT_EQ(left, (std::vector<std::size_t>{0, 2, 5}));
  EXPECT_EQ(jobsToDo(jobs({0, 1}), Resumed{}).size(), 2u);
}

TEST(BatchSteps, RowsInJobOrderMergesPlannedAndKeptRowsPlannedFirst) {
  EXPECT_EQ(rowsInJobOrder({{3, "c"}, {0, "a"}}, {{1, "b"}, {3, "old c"}, {7, "d"}}),
            "a\nb\nc\nd\n");
  EXPECT_EQ(rowsInJobOrder({}, {}), "");
}

TEST(BatchSteps, WorkerCountIsAtLeastOneAndAtMostOnePerJob) {
  EXPECT_EQ(workerCount(4, 10), 4u);
  EXPECT_EQ(workerCount(4, 2), 2u);
  EXPECT_EQ(workerCount(4, 0), 1u);
  EXPECT_GE(workerCount(0, 1000), 1u);  // the hardware's count
  EXPECT_EQ(workerCount(0, 1), 1u);
}

TEST(BatchSteps, ReadResumedKeepsTheFirstOfDuplicatesAndSkipsMissingFiles) {
  test::TempDir dir;
  const std::string scene = dir.write("s.json", sceneJson("s", "[[11, 9, 14], [9, 11, 13]]"));
  const std::vector<BatchScene> scenes = loadBatchScenes({scene});
  const std::vector<BatchJob> all = batchJobs(scenes);
  auto rowLine = [&](std::size_t job) {
    planner::PlanResult plan;
    plan.target = all[job].target;
    return io::batchRowJson(plan, scene, all[job].target_index, all[job].job);
  };
  const std::string file =
      dir.write("r.jsonl", rowLine(1) + "\n" + rowLine(1) + "\n" + rowLine(0) + "\n{\"tor");
  const Resumed r = readResumed({file, dir.file("missing.jsonl")}, scenes, all, Shard{});
  EXPECT_EQ(r.rows.size(), 2u);
  EXPECT_EQ(r.duplicates, 1u);
  EXPECT_TRUE(r.torn);
  EXPECT_EQ(r.rows.at(0), rowLine(0));
  // A row of a job outside the shard is another run's.
  EXPECT_THROW(readResumed({file}, scenes, all, Shard{1, 2}), InputError);
}

TEST(BatchSteps, ReadResumedChecksThePlannerSettingsOfEveryRow) {
  test::TempDir dir;
  const std::string scene = dir.write("s.json", sceneJson("s", "[[11, 9, 14], [9, 11, 13]]"));
  const std::vector<BatchScene> scenes = loadBatchScenes({scene});
  const std::vector<BatchJob> all = batchJobs(scenes);
  io::PlannerFlags flags;
  flags.method = "sqp";
  flags.seed = 3;
  flags.time_limit = 2.5;
  flags.overrides = {"seed"};
  auto rowLine = [&](std::size_t job, const std::string& flags_json) {
    planner::PlanResult plan;
    plan.target = all[job].target;
    return io::batchRowJson(plan, scene, all[job].target_index, all[job].job, flags_json);
  };
  const std::string file = dir.write("r.jsonl", rowLine(0, io::plannerFlagsJson(flags)) + "\n");
  const std::string settings = io::plannerFlagsJson(flags, false);
  EXPECT_EQ(settings.find("overrides"), std::string::npos);
  EXPECT_EQ(readResumed({file}, scenes, all, Shard{}, {settings}).rows.size(), 1u);
  // Which flag set a value does not matter; every value does.
  io::PlannerFlags same = flags;
  same.overrides.clear();
  EXPECT_EQ(
      readResumed({file}, scenes, all, Shard{}, {io::plannerFlagsJson(same, false)}).rows.size(),
      1u);
  for (int field = 0; field < 4; ++field) {
    io::PlannerFlags other = flags;
    if (field == 0) other.method = "paper";
    if (field == 1) other.seed = 4;
    if (field == 2) other.time_limit = 2.5000001;
    if (field == 3) other.max_restarts = 10;
    EXPECT_THROW(readResumed({file}, scenes, all, Shard{}, {io::plannerFlagsJson(other, false)}),
                 InputError)
        << field;
  }
  // No check without the run's settings; a row without any fails the check.
  const std::string bare = dir.write("bare.jsonl", rowLine(0, "") + "\n");
  EXPECT_EQ(readResumed({bare}, scenes, all, Shard{}).rows.size(), 1u);
  EXPECT_THROW(readResumed({bare}, scenes, all, Shard{}, {settings}), InputError);
}

}  // namespace
}  // namespace cannula::evaluation::detail
