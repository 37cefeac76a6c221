#include <gtest/gtest.h>

#include <cmath>

#include "cannula/geometry/sphere.h"
#include "cannula/planner/cost.h"

namespace cannula::planner {
namespace {

using geometry::ObstacleSet;
using geometry::Sphere;
using kinematics::BasePose;
using kinematics::CircularArcModel;
using kinematics::Tube;

TEST(Barrier, IsInverseSquareOutsideAndFiniteInside) {
  EXPECT_NEAR(barrierPotential(2.0, 0.01), 0.25, 1e-15);
  for (double d : {0.01, 0.0, -0.5, -100.0}) EXPECT_TRUE(std::isfinite(barrierPotential(d, 0.01)));
  // Continuous with continuous slope at eps, and increasing with penetration.
  const double eps = 0.01, h = 1e-9;
  EXPECT_NEAR(barrierPotential(eps - h, eps), barrierPotential(eps + h, eps), 1e-2);
  const double slope_in = (barrierPotential(eps, eps) - barrierPotential(eps - 1e-7, eps)) / 1e-7;
  const double slope_out = (barrierPotential(eps + 1e-7, eps) - barrierPotential(eps, eps)) / 1e-7;
  EXPECT_NEAR(slope_in / slope_out, 1.0, 1e-3);
  EXPECT_GT(barrierPotential(-1.0, eps), barrierPotential(0.0, eps));
}

// A straight backbone of length L along z beside a point obstacle at lateral
// distance a: the mean of 1/d^2 is (atan((L - z0)/a) + atan(z0/a)) / (a L).
TEST(Cost, MatchesAnalyticIntegralForAStraightLine) {
  const double L = 6.0, a = 1.5, z0 = 2.0;
  CircularArcModel model({Tube{}}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  ObstacleSet obstacles({std::make_shared<Sphere>(Eigen::Vector3d(a, 0, z0), 0.0)});
  const double exact = (std::atan((L - z0) / a) + std::atan(z0 / a)) / (a * L);
  Eigen::VectorXd q(2);
  q << L, 0.0;
  const double coarse = CostFunction(model, obstacles, 0.5, 1e-4).cost(q);
  const double fine = CostFunction(model, obstacles, 0.01, 1e-4).cost(q);
  EXPECT_NEAR(coarse, exact, 2e-2 * exact);  // trapezoidal error at the paper's spacing
  EXPECT_NEAR(fine, exact, 1e-4 * exact);
}

TEST(Cost, SumsOverObstacles) {
  CircularArcModel model({Tube{}}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  auto s1 = std::make_shared<Sphere>(Eigen::Vector3d(2, 0, 1), 0.5);
  auto s2 = std::make_shared<Sphere>(Eigen::Vector3d(-1, 3, 2), 1.0);
  Eigen::VectorXd q(2);
  q << 4.0, 0.0;
  const double both = CostFunction(model, ObstacleSet({s1, s2}), 0.5, 0.01).cost(q);
  const double one = CostFunction(model, ObstacleSet({s1}), 0.5, 0.01).cost(q);
  const double two = CostFunction(model, ObstacleSet({s2}), 0.5, 0.01).cost(q);
  EXPECT_NEAR(both, one + two, 1e-12);
}

TEST(Cost, FiniteThroughAnObstacle) {
  CircularArcModel model({Tube{}}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  ObstacleSet obstacles({std::make_shared<Sphere>(Eigen::Vector3d(0, 0, 2), 1.0)});
  Eigen::VectorXd q(2);
  q << 4.0, 0.0;
  const double c = CostFunction(model, obstacles, 0.5, 0.01).cost(q);
  EXPECT_TRUE(std::isfinite(c));
  EXPECT_GT(c, 1e3);
}

TEST(Cost, ZeroWithoutObstaclesAndAtZeroLength) {
  CircularArcModel model({Tube{}}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  Eigen::VectorXd q(2);
  q << 4.0, 0.0;
  EXPECT_EQ(CostFunction(model, ObstacleSet(), 0.5, 0.01).cost(q), 0.0);
  ObstacleSet obstacles({std::make_shared<Sphere>(Eigen::Vector3d(2, 0, 0), 1.0)});
  q << 0.0, 0.0;
  EXPECT_NEAR(CostFunction(model, obstacles, 0.5, 0.01).cost(q), 1.0, 1e-12);  // 1/d^2 at the start
}

}  // namespace
}  // namespace cannula::planner
