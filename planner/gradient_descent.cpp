#include "cannula/planner/gradient_descent.h"

#include <cmath>

namespace cannula::planner {

void Bounds::project(Eigen::VectorXd& x) const {
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    if (periodic[i]) {
      const double period = upper[i] - lower[i];
      double v = std::fmod(x[i] - lower[i], period);
      if (v < 0.0) v += period;
      if (v >= period) v = 0.0;  // fmod of a value just below a multiple can round up
      x[i] = lower[i] + v;
    } else {
      x[i] = std::min(std::max(x[i], lower[i]), upper[i]);
    }
  }
  if (feasible) feasible(x);
}

namespace {

// Central differences, one-sided where a step would leave a (non-periodic) bound.
Eigen::VectorXd numericGradient(const std::function<double(const Eigen::VectorXd&)>& f,
                                const Bounds& bounds, const Eigen::VectorXd& x, double fx,
                                const Eigen::VectorXd& step, long& evaluations) {
  Eigen::VectorXd g(x.size());
  Eigen::VectorXd probe = x;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double h = step[i];
    const bool up_ok = bounds.periodic[i] || x[i] + h <= bounds.upper[i];
    const bool down_ok = bounds.periodic[i] || x[i] - h >= bounds.lower[i];
    double f_up = fx, f_down = fx, span = 0.0;
    if (up_ok) {
      probe[i] = x[i] + h;
      f_up = f(probe);
      ++evaluations;
      span += h;
    }
    if (down_ok) {
      probe[i] = x[i] - h;
      f_down = f(probe);
      ++evaluations;
      span += h;
    }
    probe[i] = x[i];
    g[i] = span > 0.0 ? (f_up - f_down) / span : 0.0;
  }
  return g;
}

}  // namespace

GradientDescentSummary gradientDescent(const std::function<double(const Eigen::VectorXd&)>& f,
                                       const Bounds& bounds, Eigen::VectorXd& x,
                                       const GradientDescentOptions& options,
                                       const std::function<bool(const Eigen::VectorXd&)>& stop) {
  GradientDescentSummary summary;
  bounds.project(x);
  double fx = f(x);
  ++summary.evaluations;
  summary.initial_value = fx;
  summary.termination = Termination::kMaxIterations;
  summary.message = "iteration limit reached";
  Eigen::VectorXd trial(x.size());
  for (int it = 0; it < options.max_iterations; ++it) {
    Eigen::VectorXd g =
        numericGradient(f, bounds, x, fx, options.gradient_step, summary.evaluations);
    const double gnorm = g.norm();
    if (!(gnorm > 0.0) || !std::isfinite(gnorm)) {
      summary.termination = Termination::kConverged;
      summary.message = "zero gradient";
      break;
    }
    const Eigen::VectorXd direction = -g / gnorm;
    // Armijo's rule with expansion: accept t when f(x + t d) <= f(x) - sigma t |g|;
    // from an acceptable t double while 2t is acceptable too, from an
    // unacceptable one halve until acceptable.
    auto value_at = [&](double t) {
      trial = x + t * direction;
      bounds.project(trial);
      ++summary.evaluations;
      return f(trial);
    };
    auto acceptable = [&](double t, double value) {
      return value <= fx - options.armijo_sigma * t * gnorm;
    };
    double t = options.initial_step;
    double ft = value_at(t);
    if (acceptable(t, ft)) {
      for (;;) {
        const double f2 = value_at(2.0 * t);
        if (!acceptable(2.0 * t, f2) || t > 1e6) break;
        t *= 2.0;
        ft = f2;
      }
    } else {
      while (!acceptable(t, ft) && t > options.min_step) {
        t *= 0.5;
        ft = value_at(t);
      }
      if (!acceptable(t, ft)) {
        summary.termination = Termination::kNoDescent;
        summary.message = "no step along the negative gradient decreases the objective";
        break;
      }
    }
    x += t * direction;
    bounds.project(x);
    const double improvement = fx - ft;
    fx = ft;
    summary.iterations = it + 1;
    if (stop && stop(x)) {
      summary.termination = Termination::kStoppedByCallback;
      summary.message = "stopped by callback";
      break;
    }
    if (improvement <= options.function_tolerance * (1.0 + std::abs(fx))) {
      summary.termination = Termination::kConverged;
      summary.message = "relative improvement below function_tolerance";
      break;
    }
  }
  summary.final_value = fx;
  return summary;
}

}  // namespace cannula::planner
