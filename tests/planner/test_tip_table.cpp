// The global stage: the table of sampled tips (planner::TipTable) against
// brute force and the model, and the planner's seeded restarts.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "cannula/core/disk_cache.h"
#include "cannula/evaluation/problem.h"
#include "cannula/io/scene.h"
#include "cannula/kinematics/bending_model.h"
#include "cannula/kinematics/cosserat_model.h"
#include "cannula/planner/cost.h"
#include "cannula/planner/planner.h"
#include "cannula/planner/tip_table.h"
#include "kinematics_test_util.h"
#include "test_util.h"

namespace cannula::planner {
namespace {

kinematics::CircularArcModel paperRobot(const kinematics::BasePose& base = {},
                                        double inner_radius = 2.0) {
  std::vector<kinematics::Tube> tubes = {test::curved(10.0), test::curved(5.0),
                                         test::curved(inner_radius)};
  for (auto& t : tubes) t.max_length = 20.0;
  tubes[1].min_length = 0.5;
  return kinematics::CircularArcModel(tubes, base);
}

kinematics::BasePose tiltedBase() {
  return kinematics::BasePose::fromDirection(Eigen::Vector3d(3.0, -2.0, 7.0),
                                             Eigen::Vector3d(0.3, 1.0, 0.2));
}

TipTableOptions smallTable(int samples = 2000) {
  TipTableOptions o;
  o.samples = samples;
  return o;
}

TEST(TipTable, HoldsEachSampleWithItsTipInTheBaseFrameWithinTheTubesRanges) {
  const kinematics::BasePose base = tiltedBase();
  const kinematics::CircularArcModel model = paperRobot(base);
  const TipTable table = TipTable::build(model, smallTable());
  ASSERT_EQ(table.size(), 2000u);
  ASSERT_EQ(table.dof(), 6u);
  // Each tube's lengths fill [min_length, max_length], but stop at two
  // turns of the inner tube (4 pi 2 = 25.1 > 20: not reached; 20 is).
  std::vector<double> longest(3, 0.0), shortest(3, 1e9);
  for (std::size_t i = 0; i < table.size(); ++i) {
    const kinematics::Configuration q = table.configuration(i);
    if (i % 7 == 0) {
      const Eigen::Vector3d tip_W = model.tip(q);
      const Eigen::Vector3d expected_B = base.R_WB.transpose() * (tip_W - base.p_WB);
      EXPECT_LT((table.tip_B(i) - expected_B).norm(), 1e-12) << i;
    }
    for (std::size_t t = 0; t < 3; ++t) {
      const kinematics::Tube& tube = model.tube(t);
      EXPECT_GE(kinematics::length(q, t), tube.min_length);
      EXPECT_LE(kinematics::length(q, t), tube.max_length);
      EXPECT_GE(kinematics::rotation(q, t), 0.0);
      EXPECT_LT(kinematics::rotation(q, t), kTwoPi);
      longest[t] = std::max(longest[t], kinematics::length(q, t));
      shortest[t] = std::min(shortest[t], kinematics::length(q, t));
    }
  }
  for (std::size_t t = 0; t < 3; ++t) {
    EXPECT_GT(longest[t], 19.9) << t;
    EXPECT_LT(shortest[t], model.tube(t).min_length + 0.1) << t;
  }
  EXPECT_THROW(table.configuration(table.size()), std::out_of_range);
}

TEST(TipTable, SamplesAtMostTwoTurnsOfACurvedTubeAndOneWithoutAMaxLength) {
  std::vector<kinematics::Tube> tubes = {test::curved(10.0), test::curved(1.0)};
  tubes[0].max_length = 1000.0;  // bounded: two turns, 4 pi 10
  // tubes[1] unbounded: one turn, 2 pi 1
  const kinematics::CircularArcModel model(tubes, kinematics::BasePose{});
  const TipTable table = TipTable::build(model, smallTable());
  double longest[2] = {0.0, 0.0};
  for (std::size_t i = 0; i < table.size(); ++i)
    for (std::size_t t = 0; t < 2; ++t)
      longest[t] = std::max(longest[t], kinematics::length(table.configuration(i), t));
  EXPECT_LE(longest[0], 2.0 * kTwoPi * 10.0);
  EXPECT_GT(longest[0], 0.99 * 2.0 * kTwoPi * 10.0);
  EXPECT_LE(longest[1], kTwoPi);
  EXPECT_GT(longest[1], 0.99 * kTwoPi);
}

TEST(TipTable, NearestMatchesBruteForce) {
  const kinematics::CircularArcModel model = paperRobot();
  const TipTable table = TipTable::build(model, smallTable());
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-12.0, 12.0);
  std::vector<std::size_t> got;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d p(u(rng), u(rng), std::abs(u(rng)));
    const std::size_t k = 1 + static_cast<std::size_t>(trial % 40);
    table.nearest(p, k, got);
    std::vector<std::pair<double, std::size_t>> all;
    for (std::size_t i = 0; i < table.size(); ++i)
      all.emplace_back((table.tip_B(i) - p).squaredNorm(), i);
    std::sort(all.begin(), all.end());
    ASSERT_EQ(got.size(), k);
    for (std::size_t j = 0; j < k; ++j)
      EXPECT_DOUBLE_EQ((table.tip_B(got[j]) - p).squaredNorm(), all[j].first) << trial << " " << j;
  }
  table.nearest(Eigen::Vector3d::Zero(), table.size() + 10, got);
  EXPECT_EQ(got.size(), table.size());
}

TEST(TipTable, DoesNotDependOnTheThreadCountAndRoundTripsThroughItsBytes) {
  const kinematics::CircularArcModel model = paperRobot();
  const TipTable one = TipTable::build(model, smallTable(5000), 1);
  const TipTable two = TipTable::build(model, smallTable(5000), 2);
  const std::string bytes = one.serialize();
  EXPECT_EQ(bytes, two.serialize());
  const std::optional<TipTable> back = TipTable::deserialize(bytes, one.key());
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->serialize(), bytes);
  EXPECT_EQ(back->size(), one.size());
}

// The circular model, but without an answer (NaN tip) wherever the inner
// tube is rotated into [0, 1) rad: a model that cannot solve some
// configurations, as the cosserat shooting cannot.
class PartlyUnsolvable final : public kinematics::KinematicModel {
 public:
  explicit PartlyUnsolvable(kinematics::CircularArcModel inner) : inner_(std::move(inner)) {}
  std::size_t tubeCount() const override { return inner_.tubeCount(); }
  const kinematics::Tube& tube(std::size_t i) const override { return inner_.tube(i); }
  const kinematics::BasePose& base() const override { return inner_.base(); }
  static bool unsolvable(const kinematics::Configuration& q) {
    const double a = kinematics::rotation(q, 2);
    return a >= 0.0 && a < 1.0;
  }
  kinematics::Backbone backbone(const kinematics::Configuration& q) const override {
    kinematics::Backbone b = inner_.backbone(q);
    if (unsolvable(q)) b.setTip(b.tipFrame(), Eigen::Vector3d::Constant(std::nan("")));
    return b;
  }

 private:
  kinematics::CircularArcModel inner_;
};

TEST(TipTable, LeavesOutConfigurationsTheModelCannotSolveAndStillCaches) {
  const PartlyUnsolvable model(paperRobot());
  const TipTable table = TipTable::build(model, smallTable(3000), 2);
  const TipTable all = TipTable::build(paperRobot(), smallTable(3000), 2);
  // About 1 / (2 pi) of the samples are left out; the rest keep their order.
  std::size_t expected = 0;
  for (std::size_t i = 0; i < all.size(); ++i)
    if (!PartlyUnsolvable::unsolvable(all.configuration(i))) {
      ASSERT_LT(expected, table.size());
      EXPECT_EQ(table.configuration(expected), all.configuration(i));
      EXPECT_EQ(table.tip_B(expected), all.tip_B(i));
      ++expected;
    }
  EXPECT_EQ(table.size(), expected);
  EXPECT_GT(all.size() - table.size(), 300u);
  EXPECT_LT(all.size() - table.size(), 700u);
  std::vector<std::size_t> near;
  table.nearest(Eigen::Vector3d(2.0, 1.0, 15.0), 50, near);
  ASSERT_EQ(near.size(), 50u);
  for (std::size_t i : near) EXPECT_TRUE(table.tip_B(i).allFinite());
  // Its bytes hold finite numbers only, so a cache can keep it.
  const std::optional<TipTable> back = TipTable::deserialize(table.serialize(), table.key());
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->size(), table.size());
}

// A model that can snap keeps its stable samples only: a seed where no
// plan is valid (without allow_unstable) would waste the restart.
TEST(TipTable, HoldsOnlyTheStableSamplesOfAModelThatCanSnap) {
  const std::vector<kinematics::PhysicalTube> tubes = {
      test::physicalTube(20, 20, 10, 0.239, 0.201, 60e9),
      test::physicalTube(40, 20, 5, 0.16, 0.127, 60e9),
      test::physicalTube(60, 20, 2, 0.086, 0.058, 60e9)};
  const kinematics::CosseratModel model(tubes, kinematics::BasePose{});
  ASSERT_TRUE(model.reportsStability());
  const TipTable table = TipTable::build(model, smallTable(400), 2);
  EXPECT_GT(table.size(), 20u);
  EXPECT_LT(table.size(), 360u);  // the nitinol set snaps in most of its space
  for (std::size_t i = 0; i < table.size(); ++i) {
    const kinematics::Backbone b = model.backbone(table.configuration(i));
    ASSERT_TRUE(b.stable().has_value());
    EXPECT_TRUE(*b.stable()) << i;
    EXPECT_LT((b.tip() - table.tip_B(i)).norm(), 1e-12) << i;
  }
  // The bending model of the same tubes cannot snap: all its samples stay.
  const kinematics::BendingModel bending(tubes, kinematics::BasePose{});
  EXPECT_FALSE(bending.reportsStability());
  EXPECT_EQ(TipTable::build(bending, smallTable(400), 2).size(), 400u);
}

TEST(TipTable, RefusesStaleCorruptOrTruncatedBytes) {
  const kinematics::CircularArcModel model = paperRobot();
  const TipTable table = TipTable::build(model, smallTable(300));
  const std::string bytes = table.serialize();
  EXPECT_FALSE(TipTable::deserialize(bytes, table.key() + 1).has_value());
  EXPECT_FALSE(TipTable::deserialize(bytes.substr(0, bytes.size() - 9), table.key()).has_value());
  EXPECT_FALSE(TipTable::deserialize("", table.key()).has_value());
  std::string flipped = bytes;
  flipped[bytes.size() / 2] = static_cast<char>(flipped[bytes.size() / 2] ^ 0x10);
  EXPECT_FALSE(TipTable::deserialize(flipped, table.key()).has_value());
  std::string magic = bytes;
  magic[0] = 'X';
  EXPECT_FALSE(TipTable::deserialize(magic, table.key()).has_value());
}

TEST(TipTable, KeyFollowsTheRobotNotItsBase) {
  const TipTableOptions o = smallTable(100);
  const std::uint64_t here = TipTable::keyFor(paperRobot(), o);
  EXPECT_EQ(here, TipTable::keyFor(paperRobot(tiltedBase()), o));
  EXPECT_NE(here, TipTable::keyFor(paperRobot({}, 2.5), o));
  TipTableOptions more = o;
  more.samples = 101;
  EXPECT_NE(here, TipTable::keyFor(paperRobot(), more));
  // A model that moves differently with the same tubes: another key.
  class Mirrored final : public kinematics::KinematicModel {
   public:
    explicit Mirrored(const kinematics::CircularArcModel& m) : m_(m) {}
    std::size_t tubeCount() const override { return m_.tubeCount(); }
    const kinematics::Tube& tube(std::size_t i) const override { return m_.tube(i); }
    const kinematics::BasePose& base() const override { return m_.base(); }
    kinematics::Backbone backbone(const kinematics::Configuration& q) const override {
      kinematics::Configuration r = q;
      for (std::size_t t = 0; t < tubeCount(); ++t) kinematics::rotation(r, t) += 0.1;
      return m_.backbone(r);
    }

   private:
    const kinematics::CircularArcModel& m_;
  };
  const kinematics::CircularArcModel robot = paperRobot();
  EXPECT_NE(here, TipTable::keyFor(Mirrored(robot), o));
}

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

TEST(GlobalStage, StartsFromTheNearestSampledTipsLowestCostFirst) {
  const auto problem = evaluation::loadProblem(kExample);
  PlannerOptions o = problem->scene.planner;
  o.method = Method::kSqp;
  o.global_samples = 4000;
  o.global_candidates = 32;
  o.global_starts = 5;
  const Planner planner = problem->plannerWith(o);
  ASSERT_NE(planner.tipTable(), nullptr);
  const TipTable& table = *planner.tipTable();
  const Eigen::Vector3d target(10.0, 11.0, 12.0);
  const std::vector<Eigen::VectorXd> starts = planner.globalStarts(target);
  ASSERT_EQ(starts.size(), 5u);
  // Every start is one of the 32 nearest samples, in increasing cost.
  const kinematics::BasePose& base = problem->model.base();
  std::vector<std::size_t> near;
  table.nearest(base.R_WB.transpose() * (target - base.p_WB), 32, near);
  const CostFunction cost(problem->model, problem->cost_obstacles, o.spacing, o.barrier_distance);
  double previous = -1.0;
  for (const Eigen::VectorXd& q : starts) {
    const bool among = std::any_of(near.begin(), near.end(), [&](std::size_t i) {
      return (table.configuration(i) - q).norm() == 0.0;
    });
    EXPECT_TRUE(among);
    const double c = cost.cost(q);
    EXPECT_GE(c, previous);
    previous = c;
  }
  // No cheaper candidate was left out.
  std::vector<double> costs;
  for (std::size_t i : near) costs.push_back(cost.cost(table.configuration(i)));
  std::sort(costs.begin(), costs.end());
  EXPECT_DOUBLE_EQ(cost.cost(starts.front()), costs.front());
  EXPECT_DOUBLE_EQ(cost.cost(starts.back()), costs[4]);

  PlannerOptions off = o;
  off.global_starts = 0;
  EXPECT_EQ(problem->plannerWith(off).tipTable(), nullptr);
  EXPECT_TRUE(problem->plannerWith(off).globalStarts(target).empty());
  PlannerOptions paper = o;
  paper.method = Method::kPaper;
  EXPECT_EQ(problem->plannerWith(paper).tipTable(), nullptr);
}

TEST(GlobalStage, PlansDoNotDependOnTheThreadCountAndUseAGivenTableOfTheSameRobot) {
  const auto problem = evaluation::loadProblem(kExample);
  PlannerOptions o = problem->scene.planner;
  o.method = Method::kSqp;
  o.global_samples = 3000;
  PlannerOptions two = o;
  two.threads = 2;
  const Planner a = problem->plannerWith(o), b = problem->plannerWith(two);
  // The table of another robot is not used; one of this robot is shared.
  PlannerOptions given = o;
  given.tip_table = a.tipTable();
  EXPECT_EQ(problem->plannerWith(given).tipTable(), a.tipTable());
  // A planner made from another's options shares its table (batch and
  // plan make theirs so).
  EXPECT_EQ(problem->plannerWith(a.options()).tipTable(), a.tipTable());
  EXPECT_EQ(problem->plannerWith(problem->planner.options()).tipTable(),
            problem->planner.tipTable());
  PlannerOptions other = o;
  other.tip_table =
      std::make_shared<const TipTable>(TipTable::build(paperRobot(), smallTable(3000)));
  const Planner c = problem->plannerWith(other);
  EXPECT_NE(c.tipTable(), other.tip_table);
  EXPECT_EQ(c.tipTable()->serialize(), a.tipTable()->serialize());
  for (const Eigen::Vector3d& target :
       {Eigen::Vector3d(10.0, 11.0, 12.0), Eigen::Vector3d(8.0, 12.0, 9.0)}) {
    const PlanResult pa = a.plan(target), pb = b.plan(target);
    EXPECT_EQ(pa.status, pb.status);
    EXPECT_EQ(pa.restarts, pb.restarts);
    EXPECT_EQ((pa.q - pb.q).norm(), 0.0);
    EXPECT_EQ(pa.cost, pb.cost);
  }
}

// evaluation::Problem reads the table from the cache folder when there,
// else builds and stores it; a corrupt entry is rebuilt, never trusted.
TEST(GlobalStage, TheTableIsCachedByContentAndACorruptEntryIsRebuilt) {
  test::TempDir dir;
  io::Scene scene = io::loadScene(kExample);
  scene.planner.method = Method::kSqp;
  scene.planner.global_samples = 3000;
  scene.planner.field_cache = dir.path().string();
  const auto first = std::make_unique<evaluation::Problem>(scene);
  const std::shared_ptr<const TipTable> table = first->planner.tipTable();
  ASSERT_NE(table, nullptr);
  const DiskCache cache(dir.path().string());
  const std::string key = hexKey(table->key());
  const std::optional<std::string> stored = cache.read(key, "tips");
  ASSERT_TRUE(stored.has_value());
  EXPECT_EQ(*stored, table->serialize());
  // Read back: the same table.
  const auto second = std::make_unique<evaluation::Problem>(scene);
  EXPECT_EQ(second->planner.tipTable()->serialize(), table->serialize());
  // Corrupt: rebuilt and stored again, equal to the first.
  std::string bad = *stored;
  bad[bad.size() / 2] = static_cast<char>(bad[bad.size() / 2] ^ 0x01);
  cache.write(key, "tips", bad);
  const auto third = std::make_unique<evaluation::Problem>(scene);
  EXPECT_EQ(third->planner.tipTable()->serialize(), table->serialize());
  EXPECT_EQ(cache.read(key, "tips").value_or(""), table->serialize());
  // The cache turned off: nothing written.
  test::TempDir other;
  scene.planner.field_cache = other.path().string();
  scene.planner.use_field_cache = false;
  const auto off = std::make_unique<evaluation::Problem>(scene);
  EXPECT_NE(off->planner.tipTable(), nullptr);
  EXPECT_FALSE(DiskCache(other.path().string()).read(key, "tips").has_value());
}

// What the stage is for: with a single restart, one started from the
// table plans more of the example's targets validly than a random one.
TEST(GlobalStage, ASeededRestartPlansMoreTargetsThanARandomOne) {
  const auto problem = evaluation::loadProblem(kExample);
  PlannerOptions random = problem->scene.planner;
  random.method = Method::kSqp;
  random.restarts = 1;
  random.max_restarts = 1;
  random.global_starts = 0;
  PlannerOptions seeded = random;
  seeded.global_starts = 1;
  const Planner a = problem->plannerWith(random), b = problem->plannerWith(seeded);
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int random_ok = 0, seeded_ok = 0;
  for (int k = 0; k < 30; ++k) {
    const Eigen::Vector3d t(10.0 + 6.0 * u(rng), 10.0 + 6.0 * u(rng), 9.0 + 6.0 * u(rng));
    random_ok += a.plan(t).success() ? 1 : 0;
    seeded_ok += b.plan(t).success() ? 1 : 0;
  }
  EXPECT_GT(seeded_ok, random_ok);
}

// The stage's starts come in addition to the random restarts, which run
// unchanged after them (patience 0, the default): restart global_starts + k
// is the search without the stage's restart k, configuration for
// configuration, so the plan is never worse than that search's (the bench's
// "exhaustive" reference, which runs exactly `restarts`) and valid whenever
// that one is.
TEST(GlobalStage, SeededRestartsComeInAdditionSoThePlanIsNeverWorse) {
  const auto problem = evaluation::loadProblem(kExample);
  PlannerOptions seeded = problem->scene.planner;
  seeded.method = Method::kSqp;
  ASSERT_EQ(seeded.patience, 0);
  ASSERT_GT(seeded.global_starts, 0);
  seeded.restarts = 2;
  seeded.max_restarts = 2;  // as the reference: no extension past the minimum
  PlannerOptions random = seeded;
  random.global_starts = 0;
  const Planner a = problem->plannerWith(random), b = problem->plannerWith(seeded);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int cheaper = 0;
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector3d t(10.0 + 6.0 * u(rng), 10.0 + 6.0 * u(rng), 9.0 + 6.0 * u(rng));
    const PlanResult r = a.plan(t), s = b.plan(t);
    ASSERT_EQ(r.restarts, random.restarts);
    ASSERT_EQ(s.restarts, seeded.global_starts + random.restarts);
    for (int i = 0; i < r.restarts; ++i)
      EXPECT_EQ(s.outcomes[static_cast<std::size_t>(seeded.global_starts + i)].q,
                r.outcomes[static_cast<std::size_t>(i)].q)
          << "target " << k << ", random restart " << i;
    if (!r.success()) continue;
    ASSERT_TRUE(s.success()) << "target " << k << ": " << s.reason;
    EXPECT_LE(s.cost, r.cost) << "target " << k;
    cheaper += s.cost < r.cost * (1.0 - 1e-9) ? 1 : 0;
  }
  // The stage must also find something the random restarts miss.
  EXPECT_GT(cheaper, 0);
}

}  // namespace
}  // namespace cannula::planner
