// evaluation/witness.h: the planner-independent reachability witness on a
// tiny scene whose on-axis target is reachable only through a narrow hole in
// a ring of spheres; targets beyond reach or inside an obstacle; validity of
// the witness; determinism for a seed and for thread counts.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "cannula/evaluation/bench.h"
#include "cannula/evaluation/problem.h"
#include "cannula/evaluation/witness.h"
#include "cannula/io/scene.h"
#include "cannula/planner/validation.h"

namespace {

using namespace cannula;

// A straight outer tube (up to 12 cm) and a curved inner one (r = 5 cm, up
// to 4 cm) along +z from the origin. Eight spheres of radius 3 centred on a
// circle of radius 3 + gap around the z axis at z = 5 overlap each other, so
// the only way through the ring is the hole of radius `gap` around the axis:
// the target (0, 0, 10) is reached with the inner tube retracted (the arc
// would leave the axis) and the outer tube through the hole.
std::string ringScene(double gap) {
  std::string s = R"({"name": "ring", "units": "cm",
    "robot": {"tubes": [{"name": "outer", "max_length": 12.0},
                        {"name": "inner", "radius_of_curvature": 5.0, "max_length": 4.0}]},
    "start": {"position": [0, 0, 0], "direction": [0, 0, 1], "reference": [1, 0, 0]},
    "clearance": 0, "obstacles": [)";
  const double rho = 3.0 + gap;
  for (int k = 0; k < 8; ++k) {
    const double a = k * M_PI / 4.0;
    s += std::string(k > 0 ? ", " : "") + R"({"type": "sphere", "radius": 3, "center": [)" +
         std::to_string(rho * std::cos(a)) + ", " + std::to_string(rho * std::sin(a)) + ", 5]}";
  }
  s += R"(], "target": [0, 0, 10], "planner": {"tolerance": 0.3, "spacing": 0.5, "seed": 3}})";
  return s;
}

std::unique_ptr<evaluation::Problem> problem(double gap) {
  return std::make_unique<evaluation::Problem>(io::parseScene(ringScene(gap), "ring.json"));
}

evaluation::WitnessOptions small(int threads = 1, std::uint64_t seed = 1) {
  evaluation::WitnessOptions o;
  o.samples = 1 << 14;
  o.candidates = 300;
  o.threads = threads;
  o.seed = seed;
  return o;
}

planner::ValidationReport check(const evaluation::Problem& p, const Eigen::VectorXd& q,
                                const Eigen::Vector3d& target) {
  planner::ValidationOptions v;
  v.tolerance = p.scene.planner.tolerance;
  v.clearance = p.scene.clearance;
  return planner::validate(p.model, p.obstacles, q, target, v);
}

TEST(Witness, FindsThePlanThroughANarrowHoleAndItIsValid) {
  const auto p = problem(0.05);
  const evaluation::Witness w(*p, small());
  const Eigen::Vector3d target(0, 0, 10);
  const evaluation::WitnessResult r = w.find(target);
  ASSERT_TRUE(r.reachable()) << r.summary;
  EXPECT_TRUE(r.report.valid);
  const planner::ValidationReport v = check(*p, r.q, target);
  EXPECT_TRUE(v.valid) << v.reason;
  EXPECT_GT(v.min_clearance, 0.0);
  EXPECT_LT(v.min_clearance, 0.05 + 1e-9);  // the shaft runs through the hole
}

TEST(Witness, ClosedHoleTargetBeyondReachAndInsideAnObstacleAreUnreachable) {
  const auto closed = problem(-0.05);  // the spheres cover the axis
  const evaluation::WitnessResult blocked =
      evaluation::Witness(*closed, small()).find(Eigen::Vector3d(0, 0, 10));
  EXPECT_EQ(blocked.verdict, evaluation::WitnessVerdict::kCandidatesExhausted) << blocked.summary;
  EXPECT_GT(blocked.refined, 0u);
  EXPECT_EQ(blocked.q.size(), 0);

  const auto open = problem(0.05);
  const evaluation::Witness w(*open, small());
  const evaluation::WitnessResult far = w.find(Eigen::Vector3d(0, 0, 30));  // reach: 16 cm
  EXPECT_EQ(far.verdict, evaluation::WitnessVerdict::kNoSampleNear) << far.summary;
  EXPECT_GT(far.nearest, 13.0);
  // Inside a ring sphere, 1 cm from its centre, yet within the robot's reach.
  const evaluation::WitnessResult inside = w.find(Eigen::Vector3d(3.05, 0.0, 6.0));
  EXPECT_FALSE(inside.reachable()) << inside.summary;
  EXPECT_GT(inside.candidates, 0u);
}

TEST(Witness, DeterministicForASeedAndForThreadCounts) {
  const auto p = problem(0.3);
  const std::vector<Eigen::Vector3d> targets = {
      {0, 0, 10}, {1.0, 0.5, 11.0}, {-1.5, 1.0, 10.5}, {0, 0, 30}, {0.5, -1.0, 9.0}};
  const std::vector<evaluation::WitnessResult> one =
      evaluation::Witness(*p, small(1)).findAll(targets);
  const std::vector<evaluation::WitnessResult> two =
      evaluation::Witness(*p, small(2)).findAll(targets);
  ASSERT_EQ(one.size(), targets.size());
  int reachable = 0;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    EXPECT_EQ(one[i].verdict, two[i].verdict) << i;
    EXPECT_EQ(one[i].refined, two[i].refined) << i;
    ASSERT_EQ(one[i].q.size(), two[i].q.size()) << i;
    if (one[i].reachable()) {
      ++reachable;
      EXPECT_EQ(one[i].q, two[i].q) << i;  // bit for bit
      EXPECT_TRUE(check(*p, one[i].q, targets[i]).valid) << i;
    }
  }
  EXPECT_GE(reachable, 3);
}

TEST(BenchWitness, TableCountsReachableTargetsAndListsTheDefaultMethodsMisses) {
  std::string text = ringScene(0.3);
  text.replace(text.find(R"("target": [0, 0, 10])"), 20, R"("targets": [[0, 0, 10], [0, 0, 30]])");
  const std::vector<evaluation::BenchScene> scenes = {{"ring.json", text}};
  evaluation::BenchGroup g =
      evaluation::runBenchGroup("ring", "anatomy", scenes, {{planner::Method::kSqp, 0, {}}});
  evaluation::runBenchWitness(g, scenes, small());
  ASSERT_TRUE(g.witness.ran);
  ASSERT_EQ(g.witness.targets.size(), 2u);
  EXPECT_EQ(g.witness.targets[0].verdict, evaluation::WitnessVerdict::kReachable);
  EXPECT_EQ(g.witness.targets[1].verdict, evaluation::WitnessVerdict::kNoSampleNear);
  ASSERT_EQ(g.methods.size(), 1u);
  ASSERT_EQ(g.methods[0].targets.size(), 2u);
  // Pretend the planner missed the reachable target and solved the other:
  // the first is a miss with its reason, the second shows a weak witness.
  g.methods[0].targets[0].success = false;
  g.methods[0].targets[0].reason = "restarts ran out";
  g.methods[0].targets[1].success = true;
  const std::string table = evaluation::benchText({g}, planner::Method::kSqp);
  EXPECT_NE(table.find("default method missed 1 witness-reachable target:"), std::string::npos)
      << table;
  EXPECT_NE(table.find("ring / ring target 0: restarts ran out"), std::string::npos) << table;
  EXPECT_NE(table.find("not by the witness"), std::string::npos) << table;
  const nlohmann::json j = nlohmann::json::parse(evaluation::benchJson({g}, planner::Method::kSqp));
  const nlohmann::json& w = j["groups"][0]["witness"];
  EXPECT_EQ(w["reachable"], 1);
  EXPECT_EQ(w["default_successes_on_reachable"], 0);
  ASSERT_EQ(w["default_missed"].size(), 1u);
  EXPECT_EQ(w["default_missed"][0]["reason"], "restarts ran out");
  ASSERT_EQ(w["witness_missed"].size(), 1u);
  EXPECT_EQ(w["witness_missed"][0]["target"], 1);
  EXPECT_EQ(w["targets"][1]["verdict"], "no sample near");
}

TEST(ScrambledHalton, InTheUnitCubeSeededAndEvenlySpread) {
  const int dims = 6, n = 4096;
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(dims);
  for (int i = 0; i < n; ++i) {
    const Eigen::VectorXd u = evaluation::scrambledHalton(std::uint64_t(i), dims, 7);
    EXPECT_TRUE((u.array() >= 0.0).all() && (u.array() < 1.0).all());
    mean += u / n;
  }
  for (int d = 0; d < dims; ++d) EXPECT_NEAR(mean[d], 0.5, 0.01) << d;
  EXPECT_EQ(evaluation::scrambledHalton(5, dims, 7), evaluation::scrambledHalton(5, dims, 7));
  EXPECT_NE(evaluation::scrambledHalton(5, dims, 7), evaluation::scrambledHalton(5, dims, 8));
  // A first coordinate in base 2: each half of [0, 1) holds exactly half of
  // the first 2^k points, whatever the scrambling.
  int low = 0;
  for (int i = 0; i < 1024; ++i)
    low += evaluation::scrambledHalton(std::uint64_t(i), 1, 9)[0] < 0.5;
  EXPECT_EQ(low, 512);
}

}  // namespace
