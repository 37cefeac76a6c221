/// @file
/// Projected gradient descent with a numeric central-difference gradient and
/// Armijo's rule (Bazaraa, Sherali, Shetty, Nonlinear Programming, sec. 8.3):
/// the paper's inner solver.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>

namespace cannula::planner {

/// Box bounds with optionally periodic coordinates (rotations wrap in [0, 2pi)).
struct Bounds {
  Eigen::VectorXd lower;
  Eigen::VectorXd upper;
  /// Per coordinate: wrap into [lower, upper) instead of clamping.
  Eigen::Matrix<bool, Eigen::Dynamic, 1> periodic;
  /// When set, applied after the box: a projection onto a smaller feasible
  /// set inside it (a kinematic model's linear constraints).
  std::function<void(Eigen::VectorXd&)> feasible;

  /// Clamps or wraps x in place, then applies `feasible`.
  void project(Eigen::VectorXd& x) const;
};

struct GradientDescentOptions {
  double initial_step = 1e-4;  ///< first trial movement distance along -g/|g|
  double armijo_sigma = 1e-4;  ///< sufficient-decrease constant
  int max_iterations = 500;
  double function_tolerance = 1e-10;  ///< relative improvement that ends a solve
  /// Central-difference step per coordinate (one-sided at a bound).
  Eigen::VectorXd gradient_step;
  /// Smallest trial step before the rule gives up (no descent found).
  double min_step = 1e-14;
};

enum class Termination { kConverged, kNoDescent, kMaxIterations, kStoppedByCallback };

struct GradientDescentSummary {
  Termination termination = Termination::kMaxIterations;
  int iterations = 0;
  long evaluations = 0;
  double initial_value = 0.0;
  double final_value = 0.0;
  std::string message;
};

/// Minimises f over the box from x (projected first), in place. `stop`, when
/// given, is asked after every iteration whether to end the solve early.
GradientDescentSummary gradientDescent(
    const std::function<double(const Eigen::VectorXd&)>& f, const Bounds& bounds,
    Eigen::VectorXd& x, const GradientDescentOptions& options,
    const std::function<bool(const Eigen::VectorXd&)>& stop = {});

}  // namespace cannula::planner
