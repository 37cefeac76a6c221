#include <gtest/gtest.h>

#include <random>

#include "cannula/geometry/obstacle_set.h"
#include "cannula/geometry/sphere.h"

namespace cannula::geometry {
namespace {

TEST(Sphere, SignedDistanceOutsideOnAndInside) {
  const Sphere s({1, 2, 3}, 2.0);
  EXPECT_NEAR(s.signedDistance({1, 2, 8}), 3.0, 1e-15);
  EXPECT_NEAR(s.signedDistance({3, 2, 3}), 0.0, 1e-15);
  EXPECT_NEAR(s.signedDistance({1, 2.5, 3}), -1.5, 1e-15);
  EXPECT_NEAR(s.signedDistance({1, 2, 3}), -2.0, 1e-15);
}

TEST(Sphere, NearestPointAndGradientAgreeWithDistance) {
  const Sphere s({0.5, -1, 2}, 1.5);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-4, 4);
  for (int n = 0; n < 200; ++n) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    const DistanceResult r = s.distance(p);
    ASSERT_TRUE(r.has_nearest);
    EXPECT_NEAR(r.distance, s.signedDistance(p), 1e-14);
    EXPECT_NEAR(s.signedDistance(r.nearest_W), 0.0, 1e-12);
    EXPECT_NEAR(std::abs(r.distance), (p - r.nearest_W).norm(), 1e-12);
    // Gradient against central differences.
    const double h = 1e-6;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d e = Eigen::Vector3d::Unit(k) * h;
      const double fd = (s.signedDistance(p + e) - s.signedDistance(p - e)) / (2 * h);
      EXPECT_NEAR(r.gradient_W[k], fd, 1e-7);
    }
  }
}

TEST(Sphere, CentreHasZeroGradient) {
  const Sphere s({0, 0, 0}, 1.0);
  const DistanceResult r = s.distance({0, 0, 0});
  EXPECT_EQ(r.gradient_W, Eigen::Vector3d::Zero());
  EXPECT_NEAR(r.distance, -1.0, 1e-15);
}

TEST(Sphere, BoundsContainTheBall) {
  const Sphere s({1, 2, 3}, 0.5);
  EXPECT_EQ(s.bounds().min, Eigen::Vector3d(0.5, 1.5, 2.5));
  EXPECT_EQ(s.bounds().max, Eigen::Vector3d(1.5, 2.5, 3.5));
}

TEST(ObstacleSet, AnswersPerObstacle) {
  ObstacleSet set({std::make_shared<Sphere>(Eigen::Vector3d(0, 0, 0), 1.0),
                   std::make_shared<Sphere>(Eigen::Vector3d(10, 0, 0), 2.0)});
  double d[2];
  set.signedDistances({4, 0, 0}, d);
  EXPECT_NEAR(d[0], 3.0, 1e-15);
  EXPECT_NEAR(d[1], 4.0, 1e-15);
  EXPECT_NEAR(set.minSignedDistance({4, 0, 0}), 3.0, 1e-15);
  EXPECT_EQ(ObstacleSet().minSignedDistance({0, 0, 0}), std::numeric_limits<double>::infinity());
}

}  // namespace
}  // namespace cannula::geometry
