#include <gtest/gtest.h>

#include <cmath>

#include "cannula/planner/gradient_descent.h"

namespace cannula::planner {
namespace {

Bounds box(int n, double lo, double hi) {
  Bounds b{Eigen::VectorXd::Constant(n, lo),
           Eigen::VectorXd::Constant(n, hi),
           Eigen::Matrix<bool, Eigen::Dynamic, 1>::Constant(n, false),
           {}};
  return b;
}

GradientDescentOptions options(int n) {
  GradientDescentOptions o;
  o.gradient_step = Eigen::VectorXd::Constant(n, 1e-7);
  o.max_iterations = 2000;
  return o;
}

TEST(GradientDescent, FindsTheMinimumOfAQuadratic) {
  const Eigen::Vector2d centre(0.3, -0.7);
  auto f = [&](const Eigen::VectorXd& x) {
    const Eigen::Vector2d d = x - centre;
    return d[0] * d[0] + 4.0 * d[1] * d[1];
  };
  Eigen::VectorXd x(2);
  x << 2.0, 2.0;
  const auto summary = gradientDescent(f, box(2, -10, 10), x, options(2));
  EXPECT_NEAR((x - centre).norm(), 0.0, 1e-3);
  EXPECT_LT(summary.final_value, summary.initial_value);
  EXPECT_NE(summary.termination, Termination::kMaxIterations) << summary.message;
}

TEST(GradientDescent, StaysInsideBounds) {
  auto f = [](const Eigen::VectorXd& x) { return (x.array() + 5.0).square().sum(); };
  Eigen::VectorXd x = Eigen::VectorXd::Constant(3, 1.0);
  gradientDescent(f, box(3, 0.0, 2.0), x, options(3));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(x[i], 0.0, 1e-9);
}

TEST(GradientDescent, MinimisesANonSmoothNorm) {
  // The penalty term mu |x - t| is not differentiable at its minimum.
  const Eigen::Vector3d t(1, 2, 3);
  auto f = [&](const Eigen::VectorXd& x) { return 1e4 * (x - t).norm(); };
  Eigen::VectorXd x = Eigen::VectorXd::Zero(3);
  gradientDescent(f, box(3, -10, 10), x, options(3));
  EXPECT_LT((x - t).norm(), 1e-3);
}

TEST(Bounds, WrapsPeriodicCoordinates) {
  const double two_pi = 2 * M_PI;
  Bounds b{Eigen::Vector2d(0, 0),
           Eigen::Vector2d(two_pi, 1),
           Eigen::Matrix<bool, 2, 1>(true, false),
           {}};
  Eigen::VectorXd x(2);
  x << -0.5, 3.0;
  b.project(x);
  EXPECT_NEAR(x[0], two_pi - 0.5, 1e-12);
  EXPECT_EQ(x[1], 1.0);
  x << 3 * two_pi + 0.25, -1.0;
  b.project(x);
  EXPECT_NEAR(x[0], 0.25, 1e-9);
  EXPECT_EQ(x[1], 0.0);
  x << two_pi, 0.5;
  b.project(x);
  EXPECT_GE(x[0], 0.0);
  EXPECT_LT(x[0], two_pi);
}

}  // namespace
}  // namespace cannula::planner
