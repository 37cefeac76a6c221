#include <gtest/gtest.h>

#include <cmath>

#include "cannula/geometry/sphere.h"
#include "cannula/planner/validation.h"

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

}  // namespace
}  // namespace cannula::planner
