#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>

#include "cannula/core/math.h"
#include "cannula/kinematics/bending_model.h"
#include "cannula/kinematics/cosserat_model.h"
#include "kinematics_test_util.h"

namespace cannula::kinematics {
namespace {

PhysicalTube tube(double length, double curved_length, double radius, double od, double id,
                  double E = 60e9) {
  return test::physicalTube(length, curved_length, radius, od, id, E);
}

BasePose upright() {
  const Eigen::Vector3d ref(1, 0, 0);
  return BasePose::fromDirection({0, 0, 0}, {0, 0, 1}, &ref);
}

// The nitinol set of assets/example/nitinol-bending.json.
std::vector<PhysicalTube> nitinol(double shear_factor = 1.0) {
  std::vector<PhysicalTube> t = {tube(20, 20, 10, 0.239, 0.201), tube(40, 20, 5, 0.16, 0.127),
                                 tube(60, 20, 2, 0.086, 0.058)};
  for (auto& x : t) x.shear_modulus *= shear_factor;
  return t;
}

Configuration config(double l1, double a1, double l2, double a2, double l3, double a3) {
  Configuration q(6);
  q << l1, a1, l2, a2, l3, a3;
  return q;
}

TEST(CosseratModel, OneTubeIsItsOwnArc) {
  const CosseratModel c({tube(20, 20, 5, 1.0, 0.8)}, upright());
  const BendingModel b({tube(20, 20, 5, 1.0, 0.8)}, upright());
  Configuration q(2);
  q << 7.0, 1.3;
  const TwistSolution s = c.twist(q);
  ASSERT_TRUE(s.converged);
  EXPECT_TRUE(s.stable);
  EXPECT_LT((c.tip(q) - b.tip(q)).norm(), 1e-10);
  // No other tube: no torque, no twist.
  for (const auto& w : s.w) EXPECT_LT(std::abs(w[0]), 1e-12);
}

TEST(CosseratModel, TwoIdenticalTubesRotatedPiApartStayStraight) {
  const PhysicalTube t = tube(15, 15, 4, 1.0, 0.8);
  const CosseratModel model({t, t}, upright());
  Configuration q(4);
  q << 9.0, 0.4, 0.0, 0.4 + kPi;  // tips together, bases together
  const TwistSolution s = model.twist(q);
  ASSERT_TRUE(s.converged);
  const Eigen::Vector3d tip = model.backboneOf(q, s).tip();
  EXPECT_LT((tip - Eigen::Vector3d(0, 0, 9.0)).norm(), 1e-10);
}

TEST(CosseratModel, ConvergesToBendingAsTheShearModulusGrows) {
  const BendingModel bending(nitinol(), upright());
  const std::vector<Configuration> qs = {config(8, 0.3, 12, 2.0, 6, 4.1),
                                         config(15, 5.0, 5, 1.0, 10, 2.5),
                                         config(3, 1.0, 18, 3.3, 15, 0.2)};
  double previous = 0.0;
  for (const double factor : {1e3, 1e4, 1e5}) {
    const CosseratModel model(nitinol(factor), upright());
    double worst = 0.0;
    for (const Configuration& q : qs) {
      const TwistSolution s = model.twist(q);
      ASSERT_TRUE(s.converged) << factor;
      worst = std::max(worst, (model.backboneOf(q, s).tip() - bending.tip(q)).norm());
    }
    if (previous > 0.0) {
      // Compliance 1/G ten times smaller, error about ten times smaller.
      EXPECT_GT(previous / worst, 7.0) << factor;
      EXPECT_LT(previous / worst, 13.0) << factor;
    }
    previous = worst;
  }
  EXPECT_LT(previous, 1e-2);
}

TEST(CosseratModel, TheTipsAreTorqueFreeAtTheSolution) {
  const CosseratModel model(nitinol(), upright());
  std::mt19937_64 rng(4);
  for (int k = 0; k < 20; ++k) {
    Configuration q(6);
    for (std::size_t i = 0; i < 3; ++i) {
      std::uniform_real_distribution<double> l(0.0, model.tube(i).max_length), a(0.0, kTwoPi);
      length(q, i) = l(rng);
      rotation(q, i) = a(rng);
    }
    const TwistSolution s = model.twist(q);
    ASSERT_TRUE(s.converged) << k;
    EXPECT_LE(s.residual, model.options().residual_tolerance);
    // Independently of the residual: w at each tip node is 0.
    double tip_s = 0.0;
    for (std::size_t j = 0; j < 3; ++j) {
      tip_s += length(q, j);
      for (std::size_t i = 0; i < s.s.size(); ++i)
        if (s.s[i] == tip_s) {
          EXPECT_LT(std::abs(s.w[i][static_cast<Eigen::Index>(j)]) * 60, 1e-9);
        }
    }
  }
}

TEST(CosseratModel, MirrorAndRotationSymmetries) {
  const CosseratModel model(nitinol(), upright());
  const Configuration q = config(8, 0.3, 12, 2.0, 6, 4.1);
  const Eigen::Vector3d tip = model.tip(q);
  Configuration m = q, r = q;
  for (std::size_t i = 0; i < 3; ++i) {
    rotation(m, i) = -rotation(q, i);
    rotation(r, i) += 0.9;
  }
  EXPECT_LT((model.tip(m) - Eigen::Vector3d(tip.x(), -tip.y(), tip.z())).norm(), 1e-8);
  EXPECT_LT((model.tip(r) - Eigen::AngleAxisd(0.9, Eigen::Vector3d::UnitZ()) * tip).norm(), 1e-8);
}

// Two tubes that overlap over their whole curved length L, bases at the
// entry (no transmission), rotated pi apart: theta = pi is an equilibrium,
// stable exactly when L sqrt((1 + nu) k1 k2) < pi / 2 (Dupont et al. 2010;
// nu = 0.3 for the contract's default shear modulus).
bool stableAt(double lambda, double k1, double k2) {
  const double L = lambda / std::sqrt(1.3 * k1 * k2);
  const CosseratModel model({tube(L, L, 1.0 / k1, 1.0, 0.8), tube(L, L, 1.0 / k2, 0.7, 0.5, 80e9)},
                            upright());
  Configuration q(4);
  q << L, 0.0, 0.0, kPi;
  const TwistSolution s = model.twist(q);
  EXPECT_TRUE(s.converged) << lambda;
  return s.stable;
}

TEST(CosseratStability, ReproducesTheTwoTubeThreshold) {
  for (const auto& [k1, k2] : {std::pair{0.1, 0.2}, std::pair{0.05, 0.3}}) {
    EXPECT_TRUE(stableAt(0.95 * kPi / 2, k1, k2));
    EXPECT_FALSE(stableAt(1.05 * kPi / 2, k1, k2));
    // Bisection of the flip: at pi / 2 to 1e-3.
    double lo = 0.9 * kPi / 2, hi = 1.1 * kPi / 2;
    for (int i = 0; i < 12; ++i) {
      const double mid = 0.5 * (lo + hi);
      (stableAt(mid, k1, k2) ? lo : hi) = mid;
    }
    EXPECT_NEAR(0.5 * (lo + hi), kPi / 2, 1e-3 * kPi / 2);
  }
  // Aligned tubes (theta = 0) are stable however long.
  const double L = 3.0 / std::sqrt(1.3 * 0.02);
  const CosseratModel model({tube(L, L, 10, 1.0, 0.8), tube(L, L, 5, 0.7, 0.5)}, upright());
  Configuration q(4);
  q << L, 0.0, 0.0, 0.0;
  EXPECT_TRUE(model.twist(q).stable);
}

// The same two tubes behind a straight transmission: both bases at
// s = -L_s, their curved parts (length L_c) overlapping past the entry,
// rotated pi apart. Linearised about theta = pi, phi = theta - pi obeys
// phi'' = -c phi on the curved part (c = (1 + nu) k1 k2) and phi'' = 0 on the
// transmission (no curvature there), with phi = 0 at the bases and phi' = 0
// at the free tips. A nonzero solution, the bifurcation, exists when
// lambda tan(lambda) = L_c / L_s, lambda = L_c sqrt(c): the two-tube case of
// the bifurcation analysis of Gilbert, Hendrick and Webster 2016 (IEEE T-RO
// 32(1)), which lowers pi / 2 as the transmission grows.
//
// With `beyond` > 0 the inner tube ends that many L_c past the outer one,
// its curved part longer by as much: the tubes end apart. Alone there, the
// inner tube carries no torque (its tip is free and nothing twists it), so
// the overlap sees the same boundary condition and the threshold must not
// move: a check of the frozen-row determinant where the tubes end apart.
bool stableBehindTransmission(double lambda, double ratio, double k1, double k2,
                              double beyond = 0.0) {
  const double L = lambda / std::sqrt(1.3 * k1 * k2), Ls = ratio * L, e = beyond * L;
  const CosseratModel model(
      {tube(Ls + L, L, 1.0 / k1, 1.0, 0.8), tube(Ls + L + e, L + e, 1.0 / k2, 0.7, 0.5, 80e9)},
      upright());
  Configuration q(4);
  q << L, 0.0, e, kPi;
  const TwistSolution s = model.twist(q);
  EXPECT_TRUE(s.converged) << lambda << " " << ratio;
  return s.stable;
}

TEST(CosseratStability, ReproducesTheThresholdBehindATransmission) {
  for (const auto& [ratio, beyond] :
       {std::pair{0.5, 0.0}, std::pair{1.0, 0.0}, std::pair{2.0, 0.0}, std::pair{1.0, 0.3},
        std::pair{1.0, 1.0}, std::pair{2.0, 0.5}}) {
    // The root of lambda tan(lambda) = 1 / ratio in (0, pi / 2).
    double a = 1e-9, b = kPi / 2 - 1e-9;
    for (int i = 0; i < 200; ++i) {
      const double m = 0.5 * (a + b);
      (m * std::tan(m) < 1.0 / ratio ? a : b) = m;
    }
    const double expected = 0.5 * (a + b);
    EXPECT_TRUE(stableBehindTransmission(0.95 * expected, ratio, 0.1, 0.2, beyond)) << ratio;
    EXPECT_FALSE(stableBehindTransmission(1.05 * expected, ratio, 0.1, 0.2, beyond)) << ratio;
    double lo = 0.9 * expected, hi = 1.1 * expected;
    for (int i = 0; i < 12; ++i) {
      const double mid = 0.5 * (lo + hi);
      (stableBehindTransmission(mid, ratio, 0.1, 0.2, beyond) ? lo : hi) = mid;
    }
    std::printf(
        "L_s / L_c = %.1f, inner tip %.1f L_c beyond: flip at lambda = %.5f, expected %.5f\n",
        ratio, beyond, 0.5 * (lo + hi), expected);
    EXPECT_NEAR(0.5 * (lo + hi), expected, 1e-3 * expected) << ratio;
  }
}

// Two tubes overlapping over their whole curved length L, bases at the
// entry, rotated alpha apart at the base: the relative angle theta obeys
// theta'' = c sin(theta) (c = (1 + nu) k1 k2), theta(0) = alpha and
// theta'(L) = 0, whose first integral gives the tip angle theta_L in closed
// form (Webster, Romano and Cowan 2009; Dupont et al. 2010):
//   L sqrt(c) = integral from theta_L to alpha of dtheta / sqrt(2 (cos theta_L - cos theta)).
// The tip lags the base (theta_L < alpha) and the lag grows with alpha and
// with L. Solved here by quadrature (theta = theta_L + t^2, midpoint rule)
// and bisection, independently of the model's integrator.
double pendulumTipAngle(double alpha, double lambda) {
  auto length = [alpha](double tl) {
    const int n = 4000;
    const double h = std::sqrt(alpha - tl) / n;
    double sum = 0.0;
    for (int i = 0; i < n; ++i) {
      const double t = (i + 0.5) * h;
      sum += 2.0 * t / std::sqrt(2.0 * (std::cos(tl) - std::cos(tl + t * t))) * h;
    }
    return sum;
  };
  double lo = 1e-9, hi = alpha - 1e-12;  // length() falls from lo to hi
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (length(mid) > lambda ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

TEST(CosseratModel, TwoTubeTipAngleFollowsThePendulumIntegral) {
  const double k1 = 0.1, k2 = 0.2, lambda = 1.2;  // below the threshold pi / 2
  const double L = lambda / std::sqrt(1.3 * k1 * k2);
  const CosseratModel model({tube(L, L, 1.0 / k1, 1.0, 0.8), tube(L, L, 1.0 / k2, 0.7, 0.5, 80e9)},
                            upright());
  double previous = 0.0;
  for (const double alpha : {0.5, 1.0, 1.5, 2.0, 2.5, 3.0}) {
    Configuration q(4);
    q << L, 0.0, 0.0, alpha;
    const TwistSolution s = model.twist(q);
    ASSERT_TRUE(s.converged) << alpha;
    ASSERT_TRUE(s.stable) << alpha;
    ASSERT_DOUBLE_EQ(s.s.back(), L);
    const double tip = s.psi.back()[1] - s.psi.back()[0];
    const double expected = pendulumTipAngle(alpha, lambda);
    std::printf("alpha %.1f: tip angle %.6f, pendulum integral %.6f\n", alpha, tip, expected);
    EXPECT_NEAR(tip, expected, 1e-5) << alpha;
    EXPECT_LT(tip, alpha);     // the tip lags the base
    EXPECT_GT(tip, previous);  // and turns with it, monotonically (stable)
    previous = tip;
  }
}

TEST(CosseratModel, TheUncertaintyCoversAChainSixteenTimesFiner) {
  CosseratOptions fine;
  fine.tolerance = 1e-11;
  fine.max_step = 0.125 / 0.5 / 16.0;  // the default step (r = 2) over 16
  const CosseratModel coarse_model(nitinol(), upright());
  const CosseratModel fine_model(nitinol(), upright(), fine);
  for (const Configuration& q :
       {config(8, 0.3, 12, 2.0, 6, 4.1), config(15, 5.0, 5, 1.0, 10, 2.5)}) {
    const Backbone coarse = coarse_model.backbone(q), reference = fine_model.backbone(q);
    ASSERT_GT(coarse.uncertainty(), 0.0);
    // Small against any clearance that matters (measured 2.3e-3 cm at most).
    EXPECT_LT(coarse.uncertainty(), 5e-3);
    ASSERT_NEAR(coarse.totalLength(), reference.totalLength(), 1e-9);
    double worst = 0.0;
    for (int k = 0; k <= 400; ++k) {
      const double s = k / 400.0;
      worst = std::max(worst, (coarse.pointAt(s) - reference.pointAt(s)).norm());
    }
    EXPECT_LE(worst, coarse.uncertainty()) << worst << " vs " << coarse.uncertainty();
  }
}

TEST(CosseratModel, ANonConvergentShootingHasNoBackbone) {
  CosseratOptions o;
  o.max_iterations = 1;
  o.residual_tolerance = 1e-15;
  const CosseratModel model(nitinol(0.01), upright(), o);
  const Configuration q = config(15, 0.0, 15, kPi, 15, 1.0);
  const TwistSolution s = model.twist(q);
  ASSERT_FALSE(s.converged);
  EXPECT_FALSE(model.backboneOf(q, s).tip().allFinite());
}

TEST(CosseratModel, ItsTipJacobianTendsToTheBendingModelsClosedForm) {
  // The cosserat model's derivatives are central differences of its tip
  // (KinematicModel's default); stiff in torsion, they must approach the
  // bending model's closed-form Jacobian, the error shrinking like 1/G.
  // (At a configuration where no breakpoint sits at the entry: there the
  // backbone has a kink, and one-sided derivatives differ.)
  const BendingModel bending(nitinol(), upright());
  const Configuration q = config(8, 0.3, 11, 2.0, 6, 4.1);
  const Eigen::MatrixXd closed = bending.tipJacobian(q, 1.0);
  double previous = 0.0;
  for (const double factor : {1e4, 1e5}) {
    const CosseratModel model(nitinol(factor), upright());
    ASSERT_FALSE(model.hasAnalyticJacobian());
    const double error = (model.tipJacobian(q, 1.0) - closed).cwiseAbs().maxCoeff();
    if (previous > 0.0) {
      EXPECT_LT(error, 0.15 * previous) << factor;
    }
    previous = error;
  }
  EXPECT_LT(previous, 0.01);  // measured 0.0045 at G x 1e5 (0.045 at 1e4)
}

// backboneNear (the cost's finite differences) starts the shooting from the
// reference's rates: the same solution within the tolerances in fewer Newton
// iterations; with another reference, or none solved, it is backbone(q).
TEST(CosseratModel, BackboneNearStartsFromTheReferencesSolution) {
  const CosseratModel model(nitinol(), upright());
  const std::unique_ptr<KinematicModel::Workspace> workspace = model.makeWorkspace();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> length(0.5, 19.5), angle(0.0, 2 * kPi);
  int compared = 0, fewer = 0, cold_total = 0, warm_total = 0;
  for (int k = 0; k < 40; ++k) {
    const Configuration q =
        config(length(rng), angle(rng), length(rng), angle(rng), length(rng), angle(rng));
    const TwistSolution reference = model.twist(q);
    if (!reference.converged) continue;
    Backbone at_q;
    model.backbone(q, *workspace, at_q);
    ASSERT_EQ(at_q.tip(), model.backbone(q).tip());  // the plain solve, remembered
    for (const Eigen::Index i : {0, 3, 4}) {
      Configuration x = q;
      x[i] += i % 2 == 0 ? 1e-4 : 1e-6;
      Backbone near, cold = model.backbone(x);
      model.backboneNear(x, q, *workspace, near);
      const TwistSolution warm = model.twist(x, reference.initial_rate);
      const TwistSolution plain = model.twist(x);
      if (!plain.converged) continue;
      ASSERT_TRUE(warm.converged);
      ++compared;
      EXPECT_EQ(near.tip(), model.backboneOf(x, warm).tip());
      EXPECT_LT((near.tip() - cold.tip()).norm(), 1e-7) << k << " " << i;
      cold_total += plain.iterations;
      warm_total += warm.iterations;
      fewer += warm.iterations < plain.iterations ? 1 : 0;
    }
    // Another reference: the plain solve.
    Backbone other;
    model.backboneNear(q, q + Configuration::Constant(6, 0.01), *workspace, other);
    EXPECT_EQ(other.tip(), at_q.tip());
  }
  EXPECT_GT(compared, 60);
  EXPECT_GT(fewer, compared / 2);
  EXPECT_LT(2 * warm_total, cold_total);
  std::printf("backboneNear: %d differences, Newton iterations %d cold, %d warm\n", compared,
              cold_total, warm_total);
  // The default of a model that solves nothing: backbone(q), to the bit.
  const BendingModel bending(nitinol(), upright());
  const std::unique_ptr<KinematicModel::Workspace> bw = bending.makeWorkspace();
  const Configuration q = config(8, 0.3, 11, 2.0, 6, 4.1);
  Backbone a, b;
  bending.backbone(q, *bw, a);
  bending.backboneNear(q + Configuration::Constant(6, 1e-4), q, *bw, b);
  EXPECT_EQ(b.tip(), bending.backbone(q + Configuration::Constant(6, 1e-4)).tip());
}

// The stability verdict is the solution's, not the integrator's: with the
// default tolerance and arcs it agrees with a solve 10^4 times tighter
// wherever the determinant is not within 0.02 of 0. (Before the
// sensitivities were under the error control, coarse steps flipped the
// determinant's sign: the first configuration, a plan the planner had
// reported stable, has a minimum determinant of -0.34, measured +0.12.)
TEST(CosseratStability, TheVerdictDoesNotDependOnTheIntegratorsSteps) {
  const CosseratModel coarse(nitinol(), upright());
  CosseratOptions tight;
  tight.tolerance = 1e-10;
  const CosseratModel fine(nitinol(), upright(), tight);
  CosseratOptions wide;
  wide.max_step = 0.5;
  const CosseratModel wide_steps(nitinol(), upright(), wide);
  std::vector<Configuration> qs = {config(10.055665993602608, 0.2783195181231122, 0.0,
                                          2.8478344590553633, 3.3638133251538487,
                                          4.664480619263344)};
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> length(0.0, 20.0), angle(0.0, 2 * kPi);
  for (int k = 0; k < 150; ++k)
    qs.push_back(config(length(rng), angle(rng), length(rng), angle(rng), length(rng), angle(rng)));
  int compared = 0, stable = 0;
  for (std::size_t k = 0; k < qs.size(); ++k) {
    const TwistSolution reference = fine.twist(qs[k]);
    if (!reference.converged || std::abs(reference.min_determinant) < 0.02) continue;
    for (const CosseratModel* model : {&coarse, &wide_steps}) {
      const TwistSolution s = model->twist(qs[k]);
      ASSERT_TRUE(s.converged) << k;
      EXPECT_EQ(s.stable, reference.stable) << k << ": minimum determinant " << s.min_determinant
                                            << ", tight " << reference.min_determinant;
    }
    ++compared;
    stable += reference.stable ? 1 : 0;
  }
  EXPECT_GT(compared, 100);
  EXPECT_GT(stable, 5);  // both verdicts occur
  EXPECT_GT(compared - stable, 5);
  EXPECT_FALSE(coarse.twist(qs[0]).stable);
}

}  // namespace
}  // namespace cannula::kinematics
