#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/sphere.h"
#include "cannula/planner/cost.h"
#include "cannula/planner/validation.h"
#include "geometry/mesh_test_util.h"

namespace cannula::planner {
namespace {

using geometry::ObstacleSet;
using geometry::Sphere;
using kinematics::BasePose;
using kinematics::CircularArcModel;
using kinematics::Tube;

CircularArcModel straightModel(double outer_diameter = 0.0) {
  Tube t;
  t.max_length = 10.0;
  t.outer_diameter = outer_diameter;
  return CircularArcModel({t}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
}

Eigen::VectorXd q1(double l) {
  Eigen::VectorXd q(2);
  q << l, 0.0;
  return q;
}

ValidationOptions opts(double spacing = 0.5) {
  ValidationOptions o;
  o.tolerance = 0.3;
  o.spacing = spacing;
  o.accuracy = 1e-9;
  return o;
}

TEST(Validation, FindsAViolationBetweenSamplePoints) {
  // Points at z = 0 and 0.5 clear the sphere; the segment between them does not.
  const auto model = straightModel();
  ObstacleSet obstacles({std::make_shared<Sphere>(Eigen::Vector3d(0.3, 0, 0.25), 0.31)});
  for (double z : {0.0, 0.5}) EXPECT_GT(obstacles[0].signedDistance({0, 0, z}), 0.0);
  const auto report = validate(model, obstacles, q1(0.5), {0, 0, 0.5}, opts());
  EXPECT_TRUE(report.tip_ok);
  EXPECT_FALSE(report.clearance_ok);
  EXPECT_FALSE(report.valid);
  EXPECT_NEAR(report.min_clearance, -0.01, 1e-8);
}

// A configuration of the wrong size is an error naming both sizes, for the
// validation and the cost alike (never a read past q in a Release build).
TEST(Validation, WrongConfigurationSizeIsAnErrorWithTheSizes) {
  const auto model = straightModel();
  ObstacleSet obstacles({std::make_shared<Sphere>(Eigen::Vector3d(3, 0, 0), 1.0)});
  const Eigen::VectorXd q3 = Eigen::VectorXd::Constant(3, 1.0);
  try {
    validate(model, obstacles, q3, {0, 0, 1}, opts());
    FAIL() << "a configuration of 3 values was validated";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(
        std::string(e.what()),
        "validate: a configuration of 3 values, expected 2 (a length and a rotation per tube)");
  }
  const CostFunction cost(model, obstacles, 0.5, 0.01);
  EXPECT_THROW(cost.cost(q3), std::invalid_argument);
  Eigen::VectorXd gradient;
  EXPECT_THROW(cost.evaluate(q3, &gradient), std::invalid_argument);
  // A workspace of another cost function is refused too.
  const CircularArcModel other = straightModel();
  const CostFunction other_cost(other, obstacles, 0.5, 0.01);
  CostFunction::Workspace foreign = other_cost.makeWorkspace();
  EXPECT_THROW(cost.cost(q1(1.0), foreign), std::invalid_argument);
  EXPECT_NO_THROW(other_cost.cost(q1(1.0), foreign));
}

TEST(Validation, ExactClearanceOfACurvedArc) {
  // A quarter circle of radius 5 about (5, 0, 0): every point is 5 from the
  // centre, so a sphere of radius 2 there leaves 3, minus the outer radius 0.5
  // and the clearance 0.5.
  Tube t;
  t.curvature = 0.2;
  t.outer_diameter = 1.0;
  CircularArcModel model({t}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  const Eigen::VectorXd q = q1(5.0 * M_PI / 2.0);
  ObstacleSet obstacles({std::make_shared<Sphere>(Eigen::Vector3d(5, 0, 0), 2.0)});
  auto o = opts();
  o.clearance = 0.5;
  const auto report = validate(model, obstacles, q, {5, 0, 5}, o);
  EXPECT_TRUE(report.valid) << report.reason;
  EXPECT_NEAR(report.min_clearance, 2.0, 1e-9);
  // Off the arc's plane by h: sqrt(25 + h^2) - 2, less the outer radius.
  ObstacleSet off({std::make_shared<Sphere>(Eigen::Vector3d(5, 1.5, 0), 2.0)});
  EXPECT_NEAR(validate(model, off, q, {5, 0, 5}, opts()).min_clearance,
              std::sqrt(25 + 2.25) - 2.0 - 0.5, 1e-12);
}

TEST(Validation, MinimumInsideAnArcIsFoundToAccuracy) {
  // Sphere beside the middle of a straight segment, not at a sample point.
  const auto model = straightModel();
  ObstacleSet obstacles({std::make_shared<Sphere>(Eigen::Vector3d(1.0, 0, 2.37), 0.5)});
  const auto report = validate(model, obstacles, q1(5.0), {0, 0, 5}, opts(0.5));
  EXPECT_NEAR(report.min_clearance, 0.5, 1e-3 * 0.5);
  EXPECT_TRUE(report.valid);
}

TEST(Validation, GrazingIsDecidedBySign) {
  const auto model = straightModel();
  for (double gap : {1e-7, -1e-7}) {
    ObstacleSet obstacles({std::make_shared<Sphere>(Eigen::Vector3d(1.0, 0, 1.234), 1.0 - gap)});
    const auto report = validate(model, obstacles, q1(3.0), {0, 0, 3}, opts());
    EXPECT_EQ(report.valid, gap > 0) << gap << " " << report.reason;
  }
}

TEST(Validation, OuterDiameterCountsPerTube) {
  // Tube 1 (od 2) runs from z = 0 to 2, tube 2 (od 0) from 2 to 4; a sphere
  // 0.5 from the axis at z = 3 only touches tube 2, which has no thickness.
  Tube outer, inner;
  outer.outer_diameter = 2.0;
  outer.max_length = inner.max_length = 10;
  CircularArcModel model({outer, inner}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  Eigen::VectorXd q(4);
  q << 2.0, 0.0, 2.0, 0.0;
  ObstacleSet obstacles({std::make_shared<Sphere>(Eigen::Vector3d(1.0, 0, 3.5), 0.5)});
  auto report = validate(model, obstacles, q, {0, 0, 4}, opts());
  EXPECT_TRUE(report.valid) << report.reason;
  // Moved beside tube 1, the same sphere is within its radius.
  ObstacleSet near_outer({std::make_shared<Sphere>(Eigen::Vector3d(1.0, 0, 1.0), 0.5)});
  report = validate(model, near_outer, q, {0, 0, 4}, opts());
  EXPECT_FALSE(report.valid);
  EXPECT_NEAR(report.min_clearance, -0.5, 1e-3 * 0.5);  // 0.1 % of its size
}

TEST(Validation, TipAndLengthBounds) {
  const auto model = straightModel();
  ObstacleSet none;
  EXPECT_FALSE(validate(model, none, q1(3.0), {0, 0, 3.5}, opts()).valid);
  EXPECT_TRUE(validate(model, none, q1(3.0), {0, 0, 3.29}, opts()).valid);
  const auto report = validate(model, none, q1(11.0), {0, 0, 11}, opts());
  EXPECT_FALSE(report.lengths_ok);
  EXPECT_FALSE(report.valid);
  EXPECT_EQ(validate(model, none, q1(3.0), {0, 0, 3}, opts()).min_clearance,
            std::numeric_limits<double>::infinity());
}

// Random three-tube plans against spheres set just beside the backbone (some
// clear it, some cut it), checked against dense sampling: the reported
// minimum is a value actually met and within the accuracy of the sampled
// one, the verdict follows its sign, and certify_only gives the same verdict.
TEST(Validation, RandomArcsAgreeWithDenseSampling) {
  std::vector<Tube> tubes(3);
  const double radii[3] = {10.0, 5.0, 2.0};
  for (int i = 0; i < 3; ++i) {
    tubes[static_cast<std::size_t>(i)].curvature = 1.0 / radii[i];
    tubes[static_cast<std::size_t>(i)].max_length = 20.0;
    tubes[static_cast<std::size_t>(i)].outer_diameter = 0.4 - 0.1 * i;
  }
  const CircularArcModel model(tubes, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int valid = 0, invalid = 0;
  for (int trial = 0; trial < 150; ++trial) {
    Eigen::VectorXd q(6);
    for (int i = 0; i < 3; ++i) q[2 * i] = 8.0 * u(rng), q[2 * i + 1] = 2 * M_PI * u(rng);
    const kinematics::Backbone backbone = model.backbone(q);
    const auto& arcs = backbone.arcs();
    // A sphere beside a random backbone point.
    std::size_t arc_index = 0;
    do arc_index = static_cast<std::size_t>(u(rng) * 3);
    while (!(arcs[arc_index].length > 0));
    const Eigen::Vector3d p = arcs[arc_index].point(u(rng) * arcs[arc_index].length);
    const Eigen::Vector3d offset =
        Eigen::Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5).normalized() * (1.0 + u(rng));
    const double radius = offset.norm() - 0.3 + 0.4 * (u(rng) - 0.5);
    ObstacleSet obstacles({std::make_shared<Sphere>(p + offset, radius)});
    ValidationOptions o;
    o.tolerance = 1e9;  // only the clearance matters here
    o.clearance = 0.05;
    o.accuracy = 1e-6;
    // Dense reference: 20000 points per arc.
    double sampled = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < arcs.size(); ++i) {
      if (!(arcs[i].length > 0)) continue;
      const double required = 0.5 * tubes[i].outer_diameter + o.clearance;
      for (int k = 0; k <= 20000; ++k)
        sampled = std::min(
            sampled,
            obstacles[0].signedDistance(arcs[i].point(arcs[i].length * k / 20000.0)) - required);
    }
    const ValidationReport full = validate(model, obstacles, q, backbone.tip(), o);
    // The reported minimum is met somewhere, so it is at least the true one
    // (which sampling overestimates by < 1e-6 here), and within the accuracy
    // (1e-6, or 0.1 % of its size) above it.
    EXPECT_GE(full.min_clearance, sampled - 1e-6) << trial;
    EXPECT_LE(full.min_clearance, sampled + std::max(o.accuracy, 1e-3 * std::abs(sampled)) + 1e-9)
        << trial;
    o.certify_only = true;
    const ValidationReport quick = validate(model, obstacles, q, backbone.tip(), o);
    if (std::abs(sampled) < 1e-4) continue;  // too close to call by sampling
    EXPECT_EQ(full.valid, sampled > 0) << trial << " " << sampled;
    EXPECT_EQ(quick.valid, full.valid) << trial;
    EXPECT_GE(quick.min_clearance, full.min_clearance - 1e-12) << trial;
    (full.valid ? valid : invalid) += 1;
  }
  // Both verdicts were exercised.
  EXPECT_GT(valid, 20);
  EXPECT_GT(invalid, 20);
}

// A sphere that counts its distance queries.
class CountingSphere final : public geometry::Obstacle {
 public:
  CountingSphere(const Eigen::Vector3d& c, double r) : sphere_(c, r) {}
  double signedDistance(const Eigen::Vector3d& p) const override {
    ++calls;
    return sphere_.signedDistance(p);
  }
  geometry::Aabb bounds() const override { return sphere_.bounds(); }
  geometry::ObstacleKind kind() const override { return geometry::ObstacleKind::kSphere; }
  mutable int calls = 0;

 private:
  Sphere sphere_;
};

TEST(Validation, ObstaclesFarFromAnArcAreClearedByTheirBoxes) {
  Tube t;
  t.curvature = 0.1;
  t.max_length = 20.0;
  t.outer_diameter = 0.5;
  const CircularArcModel model({t}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  const Eigen::VectorXd q = q1(12.0);
  const Eigen::Vector3d tip = model.tip(q);
  auto near = std::make_shared<CountingSphere>(Eigen::Vector3d(-1.5, 0, 4), 0.5);
  auto far = std::make_shared<CountingSphere>(Eigen::Vector3d(-30, 5, 40), 2.0);
  ValidationOptions o = opts();
  o.tolerance = 1.0;
  const ValidationReport alone = validate(model, ObstacleSet({near}), q, tip, o);
  ASSERT_TRUE(alone.valid) << alone.reason;
  for (bool certify : {false, true}) {
    o.certify_only = certify;
    far->calls = 0;
    const ValidationReport both = validate(model, ObstacleSet({near, far}), q, tip, o);
    EXPECT_TRUE(both.valid);
    EXPECT_EQ(far->calls, 0) << certify;  // never asked
    if (!certify) {
      EXPECT_EQ(both.min_clearance, alone.min_clearance);
    }
    // Listed first, the far sphere still needs no query to be certified.
    far->calls = 0;
    const ValidationReport first = validate(model, ObstacleSet({far, near}), q, tip, o);
    EXPECT_TRUE(first.valid);
    if (certify) {
      EXPECT_EQ(far->calls, 0);
    } else {
      EXPECT_GT(far->calls, 0);  // nothing found yet to compare its box with
      EXPECT_NEAR(first.min_clearance, alone.min_clearance, 1e-9);
    }
  }
  // A box near enough is searched, and a violation inside it found.
  const Eigen::Vector3d on_arc = model.backbone(q).arcs()[0].point(6.0);
  auto touching = std::make_shared<CountingSphere>(on_arc + Eigen::Vector3d(0.5, 0, 0), 0.6);
  o.certify_only = true;
  EXPECT_FALSE(validate(model, ObstacleSet({far, touching}), q, tip, o).valid);
  EXPECT_GT(touching->calls, 0);
}

// An obstacle's queries as validation makes them, counted: `exact` answers
// every query unbounded (the answers validation got before requests carried
// a bound), else the request goes to the obstacle as asked.
class RequestCounter final : public geometry::Obstacle {
 public:
  RequestCounter(std::shared_ptr<const geometry::Obstacle> inner, bool exact)
      : inner_(std::move(inner)), exact_(exact) {}
  double signedDistance(const Eigen::Vector3d& p) const override {
    ++calls;
    return inner_->signedDistance(p);
  }
  geometry::DistanceResult distance(const Eigen::Vector3d& p,
                                    const geometry::DistanceRequest& request) const override {
    ++calls;
    if (request.upper_bound < std::numeric_limits<double>::infinity()) ++bounded;
    if (exact_) return inner_->distance(p, geometry::DistanceRequest{});
    const geometry::DistanceResult r = inner_->distance(p, request);
    if (r.distance < inner_->signedDistance(p)) ++cut;
    return r;
  }
  geometry::Aabb bounds() const override { return inner_->bounds(); }
  geometry::ObstacleKind kind() const override { return inner_->kind(); }
  mutable long calls = 0, bounded = 0, cut = 0;

 private:
  std::shared_ptr<const geometry::Obstacle> inner_;
  bool exact_;
};

// The upper bounds validation passes change nothing: random three-tube plans
// among meshes and spheres near the backbone get the same report (verdict,
// minimum, closest obstacle, reason) and make the same queries as with
// exact answers, in full and certify_only mode, while many queries are cut
// short.
TEST(Validation, UpperBoundsChangeNoReport) {
  std::vector<Tube> tubes(3);
  const double radii[3] = {10.0, 5.0, 2.0};
  for (int i = 0; i < 3; ++i) {
    tubes[static_cast<std::size_t>(i)].curvature = 1.0 / radii[i];
    tubes[static_cast<std::size_t>(i)].max_length = 20.0;
    tubes[static_cast<std::size_t>(i)].outer_diameter = 0.4 - 0.1 * i;
  }
  const CircularArcModel model(tubes, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  long cut = 0, bounded = 0;
  int valid = 0, invalid = 0;
  for (int trial = 0; trial < 80; ++trial) {
    Eigen::VectorXd q(6);
    for (int i = 0; i < 3; ++i) q[2 * i] = 8.0 * u(rng), q[2 * i + 1] = 2 * M_PI * u(rng);
    const kinematics::Backbone backbone = model.backbone(q);
    const auto& arcs = backbone.arcs();
    std::vector<std::shared_ptr<const geometry::Obstacle>> inner;
    for (int k = 0; k < 3; ++k) {
      std::size_t a = 0;
      do a = static_cast<std::size_t>(u(rng) * 3);
      while (!(arcs[a].length > 0));
      const Eigen::Vector3d p = arcs[a].point(u(rng) * arcs[a].length);
      const Eigen::Vector3d dir =
          Eigen::Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5).normalized();
      const double radius = 0.5 + u(rng);
      // Every third plan has an obstacle reaching (or nearly) the backbone.
      const double gap = trial % 3 == 0 && k == 0 ? 0.5 * u(rng) - 0.2 : 0.3 + u(rng);
      const Eigen::Vector3d centre = p + dir * (radius + gap);
      if (k == 2)
        inner.push_back(std::make_shared<Sphere>(centre, radius));
      else
        inner.push_back(
            std::make_shared<geometry::MeshObstacle>(test::icosphere(2, radius, centre)));
    }
    for (bool certify : {false, true}) {
      ValidationOptions o;
      o.tolerance = 1e9;
      o.clearance = 0.05;
      o.accuracy = 1e-6;
      o.certify_only = certify;
      if (trial % 2 == 1) o.spacing = 0.5;
      std::vector<std::shared_ptr<const geometry::Obstacle>> exact, asked;
      std::vector<const RequestCounter*> exact_c, asked_c;
      for (const auto& obstacle : inner) {
        auto e = std::make_shared<RequestCounter>(obstacle, true);
        auto b = std::make_shared<RequestCounter>(obstacle, false);
        exact_c.push_back(e.get());
        asked_c.push_back(b.get());
        exact.push_back(std::move(e));
        asked.push_back(std::move(b));
      }
      const ValidationReport reference = validate(model, ObstacleSet(exact), q, backbone.tip(), o);
      const ValidationReport report = validate(model, ObstacleSet(asked), q, backbone.tip(), o);
      EXPECT_EQ(report.valid, reference.valid) << trial << " " << certify;
      EXPECT_EQ(report.clearance_ok, reference.clearance_ok) << trial;
      EXPECT_EQ(report.reason, reference.reason) << trial;
      if (!certify) {
        EXPECT_EQ(report.min_clearance, reference.min_clearance) << trial;
        EXPECT_EQ(report.closest_obstacle, reference.closest_obstacle) << trial;
      } else {
        // Answers cut short are not counted: still a value met, >= the true minimum.
        EXPECT_GE(report.min_clearance, reference.min_clearance) << trial;
        if (report.min_clearance <= 0.0) {
          EXPECT_EQ(report.min_clearance, reference.min_clearance);
        }
      }
      for (std::size_t j = 0; j < inner.size(); ++j) {
        EXPECT_EQ(asked_c[j]->calls, exact_c[j]->calls) << trial << " " << j;  // same samples
        cut += asked_c[j]->cut;
        bounded += asked_c[j]->bounded;
      }
      (reference.valid ? valid : invalid) += 1;
    }
  }
  EXPECT_GT(valid, 20);
  EXPECT_GT(invalid, 20);
  EXPECT_GT(bounded, 1000);  // (printed below)
  EXPECT_GT(cut, 100);
}

}  // namespace
}  // namespace cannula::planner
