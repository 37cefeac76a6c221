// A free entry (CONTRACT section 7, issue 15): the pose space, its spread
// over restarts, validation of the pose, and plans that need the freedom.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>

#include "cannula/core/math.h"
#include "cannula/evaluation/problem.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/stl_writer.h"
#include "cannula/io/scene.h"
#include "cannula/planner/entry_space.h"
#include "cannula/planner/validation.h"
#include "free_entry_test_util.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::planner {
namespace {

using nlohmann::json;

const std::string& kWall = test::kFreeEntryWall;

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.normalized().cross(b.normalized()).norm(),
                    a.normalized().dot(b.normalized()));
}

EntryRegion disc(const Eigen::Vector3d& c, const Eigen::Vector3d& n, double r) {
  EntryRegion g;
  g.kind = EntryRegion::Kind::kDisc;
  g.center = c;
  g.normal = n.normalized();
  g.radius = r;
  return g;
}

EntryRegion ball(const Eigen::Vector3d& c, double r) {
  EntryRegion g;
  g.kind = EntryRegion::Kind::kSphere;
  g.center = c;
  g.radius = r;
  return g;
}

EntryRegion square(double half) {  // two triangles in z = 0, |x|, |y| <= half
  EntryRegion g;
  g.kind = EntryRegion::Kind::kMesh;
  g.points = {{-half, -half, 0}, {half, -half, 0}, {half, half, 0}, {-half, half, 0}};
  g.triangles = {{0, 1, 2}, {0, 2, 3}};
  return g;
}

TEST(EntrySpace, RegionDistances) {
  EXPECT_NEAR(ball({1, 2, 3}, 2.0).distance({1, 2, 8}), 3.0, 1e-12);
  EXPECT_EQ(ball({1, 2, 3}, 2.0).distance({1, 3, 3}), 0.0);
  const EntryRegion d = disc({0, 0, 0}, {0, 0, 1}, 5.0);
  EXPECT_NEAR(d.distance({3, 0, 2}), 2.0, 1e-12);  // above the disc
  EXPECT_NEAR(d.distance({8, 0, 4}), 5.0, 1e-12);  // beyond its rim: (3, 4)
  EXPECT_EQ(d.distance({0, 4, 0}), 0.0);
  EntryRegion pts;
  pts.kind = EntryRegion::Kind::kPoints;
  pts.points = {{0, 0, 0}, {10, 0, 0}};
  EXPECT_NEAR(pts.distance({7, 4, 0}), 5.0, 1e-12);
  const EntryRegion m = square(1.0);
  EXPECT_NEAR(m.distance({0.5, 0.5, 2.0}), 2.0, 1e-12);  // above a triangle
  EXPECT_NEAR(m.distance({4.0, 0.0, 0.0}), 3.0, 1e-12);  // beyond an edge
  EXPECT_NEAR(m.distance({4.0, 5.0, 0.0}), 5.0, 1e-12);  // beyond a corner (3, 4)
  EXPECT_NEAR(m.distance({-0.3, 0.9, 0.0}), 0.0, 1e-12);
}

// Every restart's pose lies in the region and the cone, restart 0 is the
// nominal pose, the poses are a function of (seed, restart) and spread.
TEST(EntrySpace, PosesLieInRegionAndConeAndSpread) {
  EntryRegion pts;
  pts.kind = EntryRegion::Kind::kPoints;
  pts.points = {{0, 0, 0}, {1, 0, 0}, {9, 0, 0}, {0, 9, 0}, {5, 5, 0}};
  const std::vector<EntryRegion> regions = {ball({1, 1, 1}, 3.0), disc({0, 0, 0}, {1, 1, 0}, 4.0),
                                            pts, square(2.0)};
  const double cone = 25.0 * kPi / 180.0;
  for (const EntryRegion& g : regions) {
    const EntryPose nominal{
        g.kind == EntryRegion::Kind::kSphere ? Eigen::Vector3d(1, 1, 1) : Eigen::Vector3d::Zero(),
        Eigen::Vector3d(0, 1, 2)};
    const EntrySpace space(nominal, std::nullopt, g, cone);
    ASSERT_TRUE(space.free());
    for (std::uint64_t seed : {1u, 7u}) {
      const EntryPose p0 = space.pose(seed, 0);
      EXPECT_EQ(p0.position, nominal.position);
      EXPECT_NEAR(angleBetween(p0.direction, nominal.direction), 0.0, 1e-12);
      std::set<std::pair<double, double>> distinct;
      double widest = 0.0;
      for (int r = 0; r < 40; ++r) {
        const EntryPose p = space.pose(seed, r);
        std::string why;
        EXPECT_TRUE(space.contains(p, &why)) << why << " restart " << r;
        EXPECT_LE(g.distance(p.position), 1e-12);
        EXPECT_LE(angleBetween(p.direction, nominal.direction), cone + 1e-12);
        EXPECT_NEAR(p.direction.norm(), 1.0, 1e-12);
        const EntryPose again = space.pose(seed, r);
        EXPECT_EQ(again.position, p.position);
        EXPECT_EQ(again.direction, p.direction);
        distinct.insert({p.position.x() + 3 * p.position.y() + 7 * p.position.z(),
                         p.direction.x() + 3 * p.direction.y()});
        widest = std::max(widest, angleBetween(p.direction, nominal.direction));
      }
      EXPECT_GE(distinct.size(), 30u);  // not one pose over and over
      EXPECT_GT(widest, 0.7 * cone);    // directions reach towards the rim
    }
    EXPECT_NE(space.pose(1, 5).direction, space.pose(7, 5).direction);  // seeds differ
  }
}

// Points: restarts visit the points in farthest-point order from the
// nominal entry, so the first restarts cover the list's extremes.
TEST(EntrySpace, PointsInFarthestPointOrder) {
  EntryRegion pts;
  pts.kind = EntryRegion::Kind::kPoints;
  pts.points = {{0, 0, 0}, {1, 0, 0}, {10, 0, 0}, {0, 10, 0}, {2, 1, 0}};
  const EntrySpace space({Eigen::Vector3d(1, 0, 0), Eigen::Vector3d::UnitZ()}, std::nullopt, pts,
                         0.0);
  // From (1,0,0): farthest is (0,10,0) (distance 10.05), then (10,0,0).
  EXPECT_EQ(space.pose(3, 1).position, Eigen::Vector3d(0, 10, 0));
  EXPECT_EQ(space.pose(3, 2).position, Eigen::Vector3d(10, 0, 0));
  // A fixed direction stays the nominal one.
  EXPECT_EQ(space.pose(3, 2).direction, Eigen::Vector3d::UnitZ());
}

TEST(EntrySpace, ContainsRejectsPosesOutside) {
  const EntrySpace space({Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ()}, std::nullopt,
                         disc({0, 0, 0}, {0, 0, 1}, 5.0), 10.0 * kPi / 180.0);
  std::string why;
  EXPECT_TRUE(space.contains({Eigen::Vector3d(4.9, 0, 0), Eigen::Vector3d::UnitZ()}));
  EXPECT_FALSE(space.contains({Eigen::Vector3d(5.1, 0, 0), Eigen::Vector3d::UnitZ()}, &why));
  EXPECT_NE(why.find("outside the start region"), std::string::npos) << why;
  EXPECT_FALSE(space.contains({Eigen::Vector3d(1, 0, 0.01), Eigen::Vector3d::UnitZ()}));
  const double a9 = 9.9 * kPi / 180.0, a11 = 10.1 * kPi / 180.0;
  EXPECT_TRUE(space.contains({Eigen::Vector3d::Zero(), {std::sin(a9), 0, std::cos(a9)}}));
  EXPECT_FALSE(space.contains({Eigen::Vector3d::Zero(), {0, std::sin(a11), std::cos(a11)}}, &why));
  EXPECT_NE(why.find("beyond the cone"), std::string::npos) << why;
  // Without a region the position is the nominal one.
  const EntrySpace cone_only({Eigen::Vector3d(1, 2, 3), Eigen::Vector3d::UnitZ()}, std::nullopt,
                             std::nullopt, 0.2);
  EXPECT_TRUE(cone_only.contains({Eigen::Vector3d(1, 2, 3), Eigen::Vector3d::UnitZ()}));
  EXPECT_FALSE(cone_only.contains({Eigen::Vector3d(1, 2, 3.001), Eigen::Vector3d::UnitZ()}));
}

// CONTRACT section 1 for the chosen direction: x_B is the reference made
// orthogonal to it (or the default axis rule without one).
TEST(EntrySpace, BaseFrameFollowsTheReferenceRule) {
  const Eigen::Vector3d ref(1, 0, 0);
  const EntrySpace space({Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ()}, ref, std::nullopt,
                         0.5);
  const Eigen::Vector3d d = Eigen::Vector3d(0.3, 0.2, 1.0).normalized();
  const kinematics::BasePose b = space.base({Eigen::Vector3d(0, 0, 0), d});
  EXPECT_NEAR((b.R_WB.col(2) - d).norm(), 0.0, 1e-15);
  const Eigen::Vector3d x = (ref - ref.dot(d) * d).normalized();
  EXPECT_NEAR((b.R_WB.col(0) - x).norm(), 0.0, 1e-15);
  EXPECT_NEAR((b.R_WB.col(1) - d.cross(x)).norm(), 0.0, 1e-15);
  const EntrySpace no_ref({Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ()}, std::nullopt,
                          std::nullopt, 0.5);
  const kinematics::BasePose c = no_ref.base({Eigen::Vector3d(0, 0, 0), d});
  const kinematics::BasePose expected =
      kinematics::BasePose::fromDirection(Eigen::Vector3d::Zero(), d);
  EXPECT_NEAR((c.R_WB - expected.R_WB).norm(), 0.0, 1e-15);
}

// The wall scene without its region and cone: the nominal entry alone.
std::string fixedVariant(const test::TempDir& dir) {
  json j = json::parse(test::readText(kWall));
  j["start"].erase("region");
  j["start"].erase("direction_cone");
  return dir.write("wall-fixed.json", j.dump());
}

using test::expectValidAtItsPose;

std::unique_ptr<evaluation::Problem> load(const std::string& path, Method method) {
  return test::loadForMethod(path, method);
}

class FreeEntryWall : public ::testing::TestWithParam<Method> {};

TEST_P(FreeEntryWall, FixedEntryFailsFreeEntrySucceeds) {
  test::TempDir dir;
  const auto fixed = load(fixedVariant(dir), GetParam());
  ASSERT_EQ(fixed->scene.planner.entry, nullptr);
  const PlanResult f = fixed->planner.plan(*fixed->scene.target);
  EXPECT_FALSE(f.success());
  EXPECT_FALSE(f.start_position.has_value());

  const auto free = load(kWall, GetParam());
  const PlanResult p = free->planner.plan(*free->scene.target);
  ASSERT_TRUE(p.success()) << p.reason;
  expectValidAtItsPose(*free, p);
  // It did move: the nominal entry cannot do it.
  EXPECT_GT((*p.start_position - free->scene.base.p_WB).norm(), 1.0);
}

INSTANTIATE_TEST_SUITE_P(Methods, FreeEntryWall, ::testing::Values(Method::kSqp, Method::kPaper),
                         [](const auto& info) { return std::string(methodName(info.param)); });

// The same seed gives the same plan for any thread count; another seed
// still gives a valid plan in the region.
TEST(FreeEntry, DeterministicPerSeedAndThreadCount) {
  const auto problem = load(kWall, Method::kSqp);
  PlannerOptions one = problem->scene.planner;
  one.threads = 1;
  PlannerOptions two = one;
  two.threads = 2;
  const PlanResult a = problem->plannerWith(one).plan(*problem->scene.target);
  const PlanResult b = problem->plannerWith(two).plan(*problem->scene.target);
  const PlanResult c = problem->plannerWith(one).plan(*problem->scene.target);
  ASSERT_TRUE(a.success()) << a.reason;
  EXPECT_EQ(a.q, b.q);
  EXPECT_EQ(a.q, c.q);
  EXPECT_EQ(*a.start_position, *b.start_position);
  EXPECT_EQ(*a.start_direction, *b.start_direction);
  EXPECT_EQ(a.restarts, b.restarts);
  PlannerOptions other = one;
  other.seed = 11;
  const PlanResult d = problem->plannerWith(other).plan(*problem->scene.target);
  if (d.success()) {
    expectValidAtItsPose(*problem, d);
  }
}

// As with a fixed entry (GlobalStage.SeededRestartsComeInAdditionSoThePlanIsNeverWorse),
// the global stage's restarts come in addition: random restart
// global_starts + k starts at the pose and from the configuration of the
// search without the stage's restart k, so it ends at the same pose and
// configuration.
TEST(FreeEntry, RandomRestartsAreThoseOfTheSearchWithoutTheGlobalStage) {
  const auto problem = load(kWall, Method::kSqp);
  PlannerOptions seeded = problem->scene.planner;
  seeded.restarts = 3;
  seeded.max_restarts = 3;
  ASSERT_GT(seeded.global_starts, 0);
  PlannerOptions random = seeded;
  random.global_starts = 0;
  const PlanResult s = problem->plannerWith(seeded).plan(*problem->scene.target);
  const PlanResult r = problem->plannerWith(random).plan(*problem->scene.target);
  ASSERT_EQ(r.restarts, 3);
  ASSERT_EQ(s.restarts, seeded.global_starts + 3);
  for (int k = 0; k < 3; ++k) {
    const auto& a = s.outcomes[static_cast<std::size_t>(seeded.global_starts + k)];
    const auto& b = r.outcomes[static_cast<std::size_t>(k)];
    EXPECT_EQ(a.q, b.q) << "random restart " << k;
    EXPECT_EQ(a.cost, b.cost) << "random restart " << k;
  }
  ASSERT_TRUE(r.success()) << r.reason;
  ASSERT_TRUE(s.success()) << s.reason;
  EXPECT_LE(s.cost, r.cost);
}

// Every region type and the cone alone, planned: each returned plan's pose
// lies in the region and the cone, and a success is valid at that pose.
TEST(FreeEntry, EveryRegionTypePlansInsideIt) {
  test::TempDir dir;
  geometry::TriangleMesh patch;  // x in [-2, 20], y in [-6, 6], z = 0
  patch.vertices = {{-2, -6, 0}, {20, -6, 0}, {20, 6, 0}, {-2, 6, 0}};
  patch.triangles = {{0, 1, 2}, {0, 2, 3}};
  dir.write("patch.stl", geometry::binaryStl(patch, "patch"));
  const std::vector<json> regions = {
      {{"type", "sphere"}, {"center", {8, 0, 0}}, {"radius", 9.0}},
      {{"type", "disc"}, {"center", {0, 0, 0}}, {"normal", {0, 0, 1}}, {"radius", 20.0}},
      {{"type", "points"}, {"points", {{0, 0, 0}, {-15, 3, 0}, {15, 0, 0}, {3, 15, 0}}}},
      {{"type", "mesh"}, {"file", "patch.stl"}, {"units", "mm"}},
      nullptr};
  int k = 0;
  for (const json& region : regions) {
    json j = json::parse(test::readText(kWall));
    if (region.is_null())
      j["start"].erase("region");
    else
      j["start"]["region"] = region;
    const std::string path = dir.write("wall-" + std::to_string(k++) + ".json", j.dump());
    const auto problem = load(path, Method::kSqp);
    const PlanResult p = problem->planner.plan(*problem->scene.target);
    ASSERT_TRUE(p.hasAttempt());
    ASSERT_TRUE(p.start_position && p.start_direction) << region.dump();
    std::string why;
    EXPECT_TRUE(
        problem->scene.planner.entry->contains({*p.start_position, *p.start_direction}, &why))
        << region.dump() << ": " << why;
    if (p.success()) {
      expectValidAtItsPose(*problem, p);
    }
    // The regions that hold the entry (15, 0, 0) under the wall's edge can do it.
    if (!region.is_null()) {
      EXPECT_TRUE(p.success()) << region.dump() << ": " << p.reason;
    }
  }
}

// Validation checks the pose first: a valid plan moved outside the region
// (or tilted beyond the cone) is invalid, whatever else holds.
TEST(FreeEntry, ValidationRejectsAPoseOutsideRegionOrCone) {
  const auto problem = load(kWall, Method::kSqp);
  const PlanResult p = problem->planner.plan(*problem->scene.target);
  ASSERT_TRUE(p.success()) << p.reason;
  const EntrySpace& entry = *problem->scene.planner.entry;
  ValidationOptions v;
  v.tolerance = problem->scene.planner.tolerance;
  v.entry = &entry;
  // Same backbone, shifted base: validity at the plan's pose, then a base
  // 21 mm from the disc's centre (outside its 20 mm radius).
  const auto at = modelAtPlanEntry(problem->model, &entry, p);
  EXPECT_TRUE(validate(*at, problem->obstacles, p.q, p.target, v).valid);
  kinematics::BasePose out = at->base();
  out.p_WB = Eigen::Vector3d(21, 0, 0);
  const auto moved = problem->model.withBase(out);
  const ValidationReport r =
      validate(*moved, problem->obstacles, p.q, p.target + (out.p_WB - at->base().p_WB), v);
  EXPECT_FALSE(r.valid);
  EXPECT_TRUE(r.tip_ok);
  EXPECT_NE(r.reason.find("outside the start region"), std::string::npos) << r.reason;
  kinematics::BasePose tilted = entry.base(
      {*p.start_position, Eigen::Vector3d(std::sin(0.2), 0.0, std::cos(0.2))});  // 11.5 degrees
  const ValidationReport t =
      validate(*problem->model.withBase(tilted), problem->obstacles, p.q, p.target, v);
  EXPECT_FALSE(t.valid);
  EXPECT_NE(t.reason.find("beyond the cone"), std::string::npos) << t.reason;
}

// An entry inside an obstacle is invalid: the entry point's own clearance
// counts like every other backbone point.
TEST(FreeEntry, EntryInsideAnObstacleIsInvalid) {
  const auto problem = load(kWall, Method::kSqp);
  const EntrySpace& entry = *problem->scene.planner.entry;
  // A straight shaft from an entry inside a sphere put on the entry.
  const geometry::ObstacleSet obstacles(
      {std::make_shared<geometry::Sphere>(Eigen::Vector3d(10, 0, 0), 1.0)});
  const auto model =
      problem->model.withBase(entry.base({Eigen::Vector3d(10, 0, 0), Eigen::Vector3d::UnitZ()}));
  Eigen::VectorXd q(4);
  q << 30.0, 0.0, 0.0, 0.0;
  ValidationOptions v;
  v.tolerance = 0.5;
  v.entry = &entry;
  const ValidationReport r = validate(*model, obstacles, q, Eigen::Vector3d(10, 0, 30), v);
  EXPECT_TRUE(r.tip_ok);
  EXPECT_FALSE(r.valid);
  EXPECT_FALSE(r.clearance_ok);
  // Moved 1.5 mm off, clear of it: valid.
  const auto clear =
      problem->model.withBase(entry.base({Eigen::Vector3d(11.5, 0, 0), Eigen::Vector3d::UnitZ()}));
  EXPECT_TRUE(validate(*clear, obstacles, q, Eigen::Vector3d(11.5, 0, 30), v).valid);
}

// Without region and cone nothing changes: a scene whose start says
// "direction_cone": 0 plans exactly as without the key.
TEST(FreeEntry, ZeroConeIsTheFixedEntry) {
  test::TempDir dir;
  json j = json::parse(test::readText(std::string(CANNULA_ASSETS_DIR) + "/example/example.json"));
  const auto a = load(dir.write("a.json", j.dump()), Method::kSqp);
  j["start"]["direction_cone"] = 0.0;
  const auto b = load(dir.write("b.json", j.dump()), Method::kSqp);
  EXPECT_EQ(b->scene.planner.entry, nullptr);
  const PlanResult pa = a->planner.plan(*a->scene.target);
  const PlanResult pb = b->planner.plan(*b->scene.target);
  EXPECT_EQ(pa.q, pb.q);
  EXPECT_FALSE(pb.start_position.has_value());
}

// The physical models move their base too.
TEST(FreeEntry, BendingModelPlansInsideTheRegion) {
  test::TempDir dir;
  json j = json::parse(
      test::readText(std::string(CANNULA_ASSETS_DIR) + "/example/nitinol-bending.json"));
  const std::vector<double> p = j["start"]["position"].get<std::vector<double>>();
  j["start"]["region"] = {{"type", "sphere"}, {"center", p}, {"radius", 0.5}};
  j["start"]["direction_cone"] = 5.0;
  j["planner"]["restarts"] = 4;
  const auto problem = load(dir.write("bending.json", j.dump()), Method::kSqp);
  const Eigen::Vector3d target = io::batchTargets(problem->scene).front();
  const PlanResult plan = problem->planner.plan(target);
  ASSERT_TRUE(plan.hasAttempt());
  ASSERT_TRUE(plan.start_position.has_value());
  EXPECT_TRUE(
      problem->scene.planner.entry->contains({*plan.start_position, *plan.start_direction}));
  if (plan.success()) {
    expectValidAtItsPose(*problem, plan);
  }
  // The moved model is the same kind of model.
  EXPECT_STREQ(modelAtPlanEntry(problem->model, problem->scene.planner.entry.get(), plan)->name(),
               "bending");
}

// Every scene model moves its base: withBase(b) answers as the same model
// built at b (the backbone bit for bit), whatever the model.
TEST(FreeEntry, EveryModelMovesItsBase) {
  for (const char* name :
       {"nitinol-circular.json", "nitinol-bending.json", "nitinol-cosserat.json"}) {
    const io::Scene scene = io::loadScene(std::string(CANNULA_ASSETS_DIR) + "/example/" + name);
    const auto model = io::robotModel(scene);
    const kinematics::BasePose b = kinematics::BasePose::fromDirection(
        Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(0.2, -0.1, 1.0), nullptr);
    const auto moved = model->withBase(b);
    ASSERT_NE(moved, nullptr) << name;
    EXPECT_STREQ(moved->name(), model->name());
    io::Scene there = scene;
    there.base = b;
    const auto built = io::robotModel(there);
    Eigen::VectorXd q = initialConfiguration(*model, scene.planner, 3);
    const kinematics::Backbone x = moved->backbone(q), y = built->backbone(q);
    EXPECT_EQ(x.tip(), y.tip()) << name;
    EXPECT_NE(x.tip(), model->backbone(q).tip()) << name;
    EXPECT_EQ(moved->base().p_WB, b.p_WB);
  }
}

// The entry moves with the tubes within a restart: one restart, which
// starts at the nominal pose (which cannot pass the wall), succeeds only
// because the search moved its entry.
TEST(FreeEntry, OneRestartMovesTheEntryOffTheNominalPose) {
  const auto problem = load(kWall, Method::kSqp);
  PlannerOptions o = problem->scene.planner;
  o.restarts = 1;
  o.max_restarts = 1;
  o.global_starts = 0;
  const PlanResult p = problem->plannerWith(o).plan(*problem->scene.target);
  EXPECT_EQ(p.restarts, 1);
  ASSERT_TRUE(p.success()) << p.reason;
  expectValidAtItsPose(*problem, p);
  EXPECT_GT((*p.start_position - problem->scene.base.p_WB).norm(), 5.0);
}

// The same wall as a mesh obstacle (distance fields for the sqp cost, the
// triangles for validation): fixed fails, free succeeds, valid at its pose.
TEST(FreeEntry, MeshWall) {
  test::TempDir dir;
  dir.write("wall.stl", geometry::binaryStl(test::boxMesh({-15, -15, 18}, {11, 15, 22}), "wall"));
  json j = json::parse(test::readText(kWall));
  j["obstacles"] = {{{"type", "mesh"}, {"file", "wall.stl"}, {"name", "wall"}}};
  const auto free = load(dir.write("mesh-free.json", j.dump()), Method::kSqp);
  j["start"].erase("region");
  j["start"].erase("direction_cone");
  const auto fixed = load(dir.write("mesh-fixed.json", j.dump()), Method::kSqp);
  EXPECT_FALSE(fixed->planner.plan(*fixed->scene.target).success());
  const PlanResult p = free->planner.plan(*free->scene.target);
  ASSERT_TRUE(p.success()) << p.reason;
  expectValidAtItsPose(*free, p);
}

}  // namespace
}  // namespace cannula::planner
