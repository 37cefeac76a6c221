// Central finite differences shared by the derivative tests (every analytic
// derivative is checked against them).
#pragma once

#include <Eigen/Core>
#include <functional>

namespace cannula::test {

/// d f / d x by central differences with step h per coordinate: the columns
/// of the m x n Jacobian of f: R^n -> R^m.
inline Eigen::MatrixXd centralJacobian(
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f, const Eigen::VectorXd& x,
    double h) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd J(f0.size(), x.size());
  Eigen::VectorXd xp = x;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    xp[i] = x[i] + h;
    const Eigen::VectorXd hi = f(xp);
    xp[i] = x[i] - h;
    const Eigen::VectorXd lo = f(xp);
    xp[i] = x[i];
    J.col(i) = (hi - lo) / (2.0 * h);
  }
  return J;
}

/// Gradient of a scalar function by central differences.
inline Eigen::VectorXd centralGradient(const std::function<double(const Eigen::VectorXd&)>& f,
                                       const Eigen::VectorXd& x, double h) {
  return centralJacobian(
             [&](const Eigen::VectorXd& y) { return Eigen::VectorXd::Constant(1, f(y)); }, x, h)
      .row(0)
      .transpose();
}

}  // namespace cannula::test
