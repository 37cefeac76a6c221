#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "cannula/core/error.h"
#include "cannula/io/plan_io.h"
#include "test_util.h"

namespace cannula::io {
namespace {

planner::PlanResult samplePlan() {
  planner::PlanResult p;
  p.status = planner::PlanStatus::kSuccess;
  p.q.resize(4);
  p.q << 1.5, 0.25, 2.0, 6.0;
  p.target = {1, 2, 3};
  p.tip = {1.01, 2, 3};
  p.tip_error = 0.01;
  p.cost = 0.5;
  p.min_clearance = std::numeric_limits<double>::infinity();
  p.time_s = 0.125;
  p.method = planner::Method::kPaper;
  return p;
}

TEST(PlanIo, ContractKeysInOrder) {
  const auto j = nlohmann::ordered_json::parse(planToJson(samplePlan(), "a/s.json"));
  std::vector<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.push_back(it.key());
  const std::vector<std::string> expected{"scene",     "target", "status",        "tubes", "tip",
                                          "tip_error", "cost",   "min_clearance", "time_s"};
  ASSERT_GE(keys.size(), expected.size());
  EXPECT_EQ(std::vector<std::string>(keys.begin(), keys.begin() + 9), expected);
  EXPECT_EQ(j["scene"], "a/s.json");
  EXPECT_EQ(j["status"], "success");
  EXPECT_EQ(j["tubes"][1]["rotation"], 6.0);
  EXPECT_TRUE(j["min_clearance"].is_null());  // no obstacles: +inf has no JSON form
  EXPECT_FALSE(j.contains("reason"));
}

TEST(PlanIo, FailedPlanCarriesReason) {
  auto p = samplePlan();
  p.status = planner::PlanStatus::kFailed;
  p.reason = "no luck";
  const auto j = nlohmann::json::parse(planToJson(p, "s.json"));
  EXPECT_EQ(j["status"], "failed");
  EXPECT_EQ(j["reason"], "no luck");
  p.q.resize(0);
  const auto k = nlohmann::json::parse(planToJson(p, "s.json"));
  EXPECT_FALSE(k.contains("tubes"));
}

TEST(PlanIo, RoundTrip) {
  test::TempDir dir;
  const std::string path = dir.file("plan.json");
  writeFileAtomically(path, planToJson(samplePlan(), "s.json"));
  const planner::PlanResult back = loadPlan(path);
  EXPECT_TRUE(back.success());
  ASSERT_EQ(back.q.size(), 4);
  EXPECT_EQ(back.q[0], 1.5);  // full precision
  EXPECT_EQ(back.q[3], 6.0);
  EXPECT_EQ(back.target, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(back.method, planner::Method::kPaper);
}

// The method is a type once read: a plan naming an unknown one is bad input,
// one naming none has none; names and types map one to one.
TEST(PlanIo, MethodIsParsedOnce) {
  test::TempDir dir;
  const std::string json = planToJson(samplePlan(), "s.json");
  const std::size_t at = json.find("\"method\":\"paper\"");
  ASSERT_NE(at, std::string::npos) << json;
  std::string unknown = json;
  unknown.replace(at, std::string("\"method\":\"paper\"").size(), "\"method\":\"newton\"");
  const std::string path = dir.write("unknown.json", unknown);
  try {
    loadPlan(path);
    FAIL() << "an unknown method was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": method: unknown method \"newton\" (expected "
                                                "\"paper\" or \"sqp\")"),
              std::string::npos)
        << e.what();
  }
  planner::PlanResult none = samplePlan();
  none.method.reset();
  const std::string without = planToJson(none, "s.json");
  EXPECT_EQ(without.find("\"method\""), std::string::npos) << without;
  EXPECT_FALSE(loadPlan(dir.write("none.json", without)).method.has_value());
  for (const planner::Method m : {planner::Method::kSqp, planner::Method::kPaper})
    EXPECT_EQ(planner::parseMethod(planner::methodName(m)), m);
  EXPECT_FALSE(planner::parseMethod("SQP").has_value());
  EXPECT_THROW(planner::methodFromName("gradient"), std::invalid_argument);
}

TEST(PlanIo, AtomicWriteLeavesNoTemporaryAndFailsCleanly) {
  test::TempDir dir;
  const std::string path = dir.file("out.json");
  writeFileAtomically(path, "one");
  writeFileAtomically(path, "two");
  EXPECT_EQ(test::readText(path), "two");
  std::size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    (void)entry;
    ++files;
  }
  EXPECT_EQ(files, 1u);
  EXPECT_THROW(writeFileAtomically(dir.file("missing/out.json"), "x"), InputError);
}

TEST(PlanIo, BadPlanFileNamesKey) {
  test::TempDir dir;
  const std::string path =
      dir.write("p.json", R"({"status": "success", "tubes": [{"length": 1}]})");
  try {
    loadPlan(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tubes[0].rotation: missing"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace cannula::io
