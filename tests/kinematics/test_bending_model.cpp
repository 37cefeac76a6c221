#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "cannula/core/math.h"
#include "cannula/kinematics/bending_model.h"
#include "cannula/kinematics/kinematic_model.h"
#include "finite_difference.h"
#include "kinematics_test_util.h"

namespace cannula::kinematics {
namespace {

PhysicalTube tube(double length, double curved_length, double radius, double od, double id,
                  double E = 50e9) {
  return test::physicalTube(length, curved_length, radius, od, id, E);
}

Tube circular(double radius) {
  Tube t;
  t.curvature = 1.0 / radius;
  return t;
}

BasePose upright() {
  const Eigen::Vector3d ref(1, 0, 0);
  return BasePose::fromDirection({0, 0, 0}, {0, 0, 1}, &ref);
}

BasePose tilted() { return BasePose::fromDirection({1.0, -2.0, 0.5}, {0.3, -0.4, 0.87}); }

// Three tubes of similar stiffness with straight proximal parts: every
// breakpoint kind appears, and tubes bend each other.
std::vector<PhysicalTube> threeTubes() {
  return {tube(12.0, 5.0, 8.0, 1.2, 1.0), tube(18.0, 6.0, 5.0, 0.9, 0.75),
          tube(24.0, 4.0, 3.0, 0.6, 0.5)};
}

// Uniform in the model's box, rotations in [0, 2 pi).
Configuration randomInBox(const KinematicModel& model, std::mt19937_64& rng) {
  Configuration q(static_cast<Eigen::Index>(model.dof()));
  for (std::size_t i = 0; i < model.tubeCount(); ++i) {
    std::uniform_real_distribution<double> l(model.tube(i).min_length, model.tube(i).max_length),
        a(0.0, kTwoPi);
    length(q, i) = l(rng);
    rotation(q, i) = a(rng);
  }
  return q;
}

TEST(PhysicalTubeSet, BoxBoundsAndTranslationsFollowTheContractsRules) {
  const PhysicalTubeSet set(threeTubes());
  EXPECT_DOUBLE_EQ(set.view(0).max_length, 12.0);
  EXPECT_DOUBLE_EQ(set.view(1).max_length, 6.0);
  EXPECT_DOUBLE_EQ(set.view(2).max_length, 6.0);
  EXPECT_EQ(set.constraintMatrix().rows(), 0);
  // beta from q and back.
  Configuration q(6);
  q << 3.0, 0.1, 2.0, 0.2, 4.0, 0.3;
  const std::vector<double> beta = set.translations(q);
  ASSERT_EQ(beta.size(), 3u);
  EXPECT_DOUBLE_EQ(beta[0], 3.0 - 12.0);
  EXPECT_DOUBLE_EQ(beta[1], 5.0 - 18.0);
  EXPECT_DOUBLE_EQ(beta[2], 9.0 - 24.0);
  // Feasibility in beta: beta_1 >= beta_2 >= beta_3, all <= 0.
  EXPECT_GE(beta[0], beta[1]);
  EXPECT_GE(beta[1], beta[2]);
  const Configuration back = set.fromBaseValues(beta, {0.1, 0.2, 0.3});
  EXPECT_LT((back - q).norm(), 1e-14);
}

TEST(PhysicalTubeSet, TranslationBoundsBoundTheFirstBoxAndConstrainTheRest) {
  std::vector<PhysicalTube> tubes = threeTubes();
  tubes[0].translation_min = -10.0;  // l_1 >= 2
  tubes[1].translation_max = -14.0;  // l_1 + l_2 <= 4
  tubes[2].translation_min = -20.0;  // l_1 + l_2 + l_3 >= 4
  const BendingModel model(tubes, upright());
  EXPECT_DOUBLE_EQ(model.tube(0).min_length, 2.0);
  ASSERT_EQ(model.constraintMatrix().rows(), 2);
  Configuration q(6);
  q << 2.0, 0, 1.0, 0, 1.5, 0;  // s = 2, 3, 4.5
  EXPECT_EQ(model.violatedConstraint(q), -1);
  q << 2.0, 0, 2.5, 0, 1.5, 0;  // s_2 = 4.5 > 4
  EXPECT_EQ(model.violatedConstraint(q), 1 - 1);
  q << 2.0, 0, 1.0, 0, 0.5, 0;  // s_3 = 3.5 < 4
  EXPECT_EQ(model.violatedConstraint(q), 1);
  // Bounds that leave nothing feasible are refused.
  tubes[1].translation_max = -17.0;  // l_1 + l_2 <= 1, but l_1 >= 2
  EXPECT_THROW(BendingModel(tubes, upright()), std::invalid_argument);
}

TEST(PhysicalTubeSet, RefusesTubesThatCannotBe) {
  std::vector<PhysicalTube> tubes = threeTubes();
  tubes[2].length = 10.0;  // shorter than the tube around it
  EXPECT_THROW(PhysicalTubeSet{tubes}, std::invalid_argument);
  tubes = threeTubes();
  tubes[1].inner_diameter = tubes[1].outer_diameter;
  EXPECT_THROW(PhysicalTubeSet{tubes}, std::invalid_argument);
  tubes = threeTubes();
  tubes[0].curved_length = 13.0;
  EXPECT_THROW(PhysicalTubeSet{tubes}, std::invalid_argument);
  tubes = threeTubes();
  tubes[0].youngs_modulus = std::nan("");
  EXPECT_THROW(PhysicalTubeSet{tubes}, std::invalid_argument);
}

TEST(BendingModel, OneTubeFollowsItsOwnArcs) {
  // Fully curved: the exposed part is one arc of the tube's curvature.
  const BendingModel whole({tube(20.0, 20.0, 5.0, 1.0, 0.8)}, tilted());
  const CircularArcModel circle({Tube{"", 0.2}}, tilted());
  Configuration q(2);
  q << 7.0, 1.3;
  const Backbone b = whole.backbone(q);
  ASSERT_EQ(b.arcs().size(), 1u);
  EXPECT_NEAR(b.arcs()[0].curvature, 0.2, 1e-15);
  EXPECT_NEAR(b.arcs()[0].length, 7.0, 1e-15);
  EXPECT_LT((b.tip() - circle.tip(q)).norm(), 1e-13);
  EXPECT_LT((b.tipFrame() - circle.backbone(q).tipFrame()).norm(), 1e-13);
  // Curved over its last 4 only: 3 straight, then 4 along the arc.
  const BendingModel part({tube(20.0, 4.0, 5.0, 1.0, 0.8)}, tilted());
  const Backbone p = part.backbone(q);
  ASSERT_EQ(p.arcs().size(), 2u);
  EXPECT_EQ(p.arcs()[0].curvature, 0.0);
  EXPECT_NEAR(p.arcs()[0].length, 3.0, 1e-15);
  Arc expected;
  expected.R_WS = tilted().R_WB * Eigen::AngleAxisd(1.3, Eigen::Vector3d::UnitZ()).matrix();
  expected.p_WS = tilted().p_WB + 3.0 * tilted().R_WB.col(2);
  expected.curvature = 0.2;
  EXPECT_LT((p.tip() - expected.point(4.0)).norm(), 1e-13);
}

TEST(BendingModel, TwoIdenticalTubesRotatedPiApartAreStraight) {
  const PhysicalTube t = tube(15.0, 15.0, 4.0, 1.0, 0.8);
  PhysicalTube inner = t;
  inner.length = 20.0;
  const BendingModel model({t, inner}, tilted());
  for (const double alpha : {0.0, 0.7, 2.9}) {
    Configuration q(4);
    q << 9.0, alpha, 0.0, alpha + kPi;  // tips together: all overlap
    const Backbone b = model.backbone(q);
    const Eigen::Vector3d straight = tilted().p_WB + 9.0 * tilted().R_WB.col(2);
    EXPECT_LT((b.tip() - straight).norm(), 1e-13) << alpha;
    // The inner tube's exposed part then curves on its own.
    q[2] = 2.0;
    const Backbone c = model.backbone(q);
    ASSERT_EQ(c.arcs().size(), 2u);
    EXPECT_LT(c.arcs()[0].curvature, 1e-15);
    EXPECT_NEAR(c.arcs()[1].curvature, 0.25, 1e-15);
  }
}

// Each tube 10^ratio times stiffer than the next inner one, all fully
// curved: the contract's section 1 backbone in the limit, the error
// shrinking like 1 / ratio.
BendingModel dominated(double ratio, const BasePose& base) {
  return BendingModel({tube(5.0 * kPi, 5.0 * kPi, 10.0, 1.0, 0.8, 1e9 * ratio * ratio),
                       tube(7.5 * kPi, 7.5 * kPi, 5.0, 1.0, 0.8, 1e9 * ratio),
                       tube(10.0 * kPi, 10.0 * kPi, 2.0, 1.0, 0.8, 1e9)},
                      base);
}

TEST(BendingModel, StiffnessDominanceGivesTheContractsBackbone) {
  // The contract's test vectors (two tubes, r = 10, 5).
  const auto two = [](double ratio) {
    return BendingModel({tube(5.0 * kPi, 5.0 * kPi, 10.0, 1.0, 0.8, 1e9 * ratio),
                         tube(7.5 * kPi, 7.5 * kPi, 5.0, 1.0, 0.8, 1e9)},
                        upright());
  };
  Configuration q(4);
  q << 5.0 * kPi, 0.0, 2.5 * kPi, 0.0;
  EXPECT_LT((two(1e12).tip(q) - Eigen::Vector3d(15, 0, 5)).norm(), 1e-9);
  q << 5.0 * kPi, kPi / 2, 2.5 * kPi, kPi / 2;
  EXPECT_LT((two(1e12).tip(q) - Eigen::Vector3d(0, 15, 5)).norm(), 1e-9);
  // At rotations that differ, the stiff outer tube still wins, error ~ 1/ratio.
  const CircularArcModel contract({circular(10.0), circular(5.0), circular(2.0)}, tilted());
  double previous = 0.0;
  for (const double ratio : {1e3, 1e4, 1e5}) {
    const BendingModel model = dominated(ratio, tilted());
    double worst = 0.0;
    std::mt19937_64 same(11);
    for (int k = 0; k < 50; ++k) {
      const Configuration x = randomInBox(model, same);
      worst = std::max(worst, (model.tip(x) - contract.tip(x)).norm());
    }
    EXPECT_LT(worst, 200.0 / ratio) << ratio;
    if (previous > 0.0) {
      // Ten times the ratio, about a tenth of the error.
      EXPECT_GT(previous / worst, 7.0) << ratio;
      EXPECT_LT(previous / worst, 13.0) << ratio;
    }
    previous = worst;
  }
}

TEST(BendingModel, MirrorAndRotationSymmetries) {
  const BendingModel model(threeTubes(), upright());
  std::mt19937_64 rng(3);
  for (int k = 0; k < 20; ++k) {
    const Configuration q = randomInBox(model, rng);
    const Eigen::Vector3d tip = model.tip(q);
    // alpha -> -alpha mirrors across the base's x-z plane.
    Configuration m = q;
    for (std::size_t i = 0; i < 3; ++i) rotation(m, i) = -rotation(q, i);
    const Eigen::Vector3d mirrored = model.tip(m);
    EXPECT_LT((mirrored - Eigen::Vector3d(tip.x(), -tip.y(), tip.z())).norm(), 1e-12);
    // alpha -> alpha + c turns the whole backbone by c about z_B.
    Configuration r = q;
    for (std::size_t i = 0; i < 3; ++i) rotation(r, i) += 0.9;
    const Eigen::Vector3d turned = Eigen::AngleAxisd(0.9, Eigen::Vector3d::UnitZ()) * tip;
    EXPECT_LT((model.tip(r) - turned).norm(), 1e-12);
  }
}

// Derivatives against central differences, at random configurations of a
// set where tubes bend each other, at a tilted base.
constexpr double kStep = 1e-6;
constexpr double kTol = 1e-6;

TEST(BendingJacobian, MatchesCentralDifferences) {
  const BendingModel model(threeTubes(), tilted());
  auto ws = model.makeWorkspace();
  std::mt19937_64 rng(5);
  int checked_arcs = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Configuration q = randomInBox(model, rng);
    Backbone b;
    model.backbone(q, *ws, b);
    const BackboneDerivatives* d = model.derivatives(q, b, *ws);
    ASSERT_NE(d, nullptr);
    // The tip, as tipAndJacobian gives it too.
    const Eigen::MatrixXd J_tip = d->tip();
    const Eigen::MatrixXd numeric = test::centralJacobian(
        [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return model.tip(x); }, q, kStep);
    EXPECT_LT((J_tip - numeric).cwiseAbs().maxCoeff(), kTol) << "trial " << trial;
    Eigen::Vector3d tip;
    PointJacobian J;
    auto other = model.makeWorkspace();
    model.tipAndJacobian(q, 1.0, *other, tip, J);
    EXPECT_LT((Eigen::MatrixXd(J) - J_tip).cwiseAbs().maxCoeff(), 1e-13);
    // Points at fixed fractions of each arc, arc lengths, sample gradients.
    const std::size_t arcs = b.arcs().size();
    const auto sameArcs = [&](const Eigen::VectorXd& x) {
      return model.backbone(x).arcs().size() == arcs;
    };
    Eigen::VectorXd xp = q;
    bool stable = true;
    for (Eigen::Index i = 0; i < q.size() && stable; ++i) {
      xp[i] = q[i] + kStep;
      stable = sameArcs(xp);
      xp[i] = q[i] - kStep;
      stable = stable && sameArcs(xp);
      xp[i] = q[i];
    }
    if (!stable) continue;  // a breakpoint crossed: no derivative there
    for (std::size_t k = 0; k < arcs; ++k) {
      for (const double f : {0.0, 0.37, 1.0}) {
        const Eigen::MatrixXd numeric_point = test::centralJacobian(
            [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
              const Arc a = model.backbone(x).arcs()[k];
              return a.point(f * a.length);
            },
            q, kStep);
        EXPECT_LT((Eigen::MatrixXd(d->point(k, f)) - numeric_point).cwiseAbs().maxCoeff(), kTol)
            << "trial " << trial << " arc " << k << " fraction " << f;
      }
      Eigen::VectorXd dl = Eigen::VectorXd::Zero(q.size());
      d->addLengthGradient(k, 1.0, dl);
      const Eigen::VectorXd numeric_length = test::centralGradient(
          [&](const Eigen::VectorXd& x) { return model.backbone(x).arcs()[k].length; }, q, kStep);
      EXPECT_LT((dl - numeric_length).cwiseAbs().maxCoeff(), kTol);
      // sum_j g_j . P_j over samples with random g_j.
      std::vector<ArcSample> samples(5);
      std::uniform_real_distribution<double> u(-1.0, 1.0);
      for (std::size_t j = 0; j < samples.size(); ++j) {
        const Arc& a = b.arcs()[k];
        samples[j].fraction = double(j) / 4.0;
        samples[j].p_W = a.point(samples[j].fraction * a.length);
        samples[j].tangent_W = a.frame(samples[j].fraction * a.length).col(2);
        samples[j].g_W = Eigen::Vector3d(u(rng), u(rng), u(rng));
      }
      Eigen::VectorXd g = Eigen::VectorXd::Zero(q.size());
      d->addSampleGradients(k, samples.data(), samples.size(), g);
      const Eigen::VectorXd numeric_g = test::centralGradient(
          [&](const Eigen::VectorXd& x) {
            const Arc a = model.backbone(x).arcs()[k];
            double sum = 0.0;
            for (const ArcSample& s : samples) sum += s.g_W.dot(a.point(s.fraction * a.length));
            return sum;
          },
          q, kStep);
      EXPECT_LT((g - numeric_g).cwiseAbs().maxCoeff(), kTol) << "trial " << trial << " arc " << k;
      ++checked_arcs;
    }
  }
  EXPECT_GT(checked_arcs, 100);
}

TEST(BendingJacobian, HoldsAtAStraightArc) {
  // Two identical tubes pi apart: the overlap has zero curvature, where the
  // bending direction is undefined but the derivatives are not.
  const PhysicalTube t = tube(15.0, 15.0, 4.0, 1.0, 0.8);
  PhysicalTube inner = t;
  inner.length = 20.0;
  const BendingModel model({t, inner}, tilted());
  Configuration q(4);
  q << 9.0, 0.4, 3.0, 0.4 + kPi;
  const Backbone b = model.backbone(q);
  auto ws = model.makeWorkspace();
  const BackboneDerivatives* d = model.derivatives(q, b, *ws);
  const Eigen::MatrixXd numeric = test::centralJacobian(
      [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return model.tip(x); }, q, kStep);
  EXPECT_LT((Eigen::MatrixXd(d->tip()) - numeric).cwiseAbs().maxCoeff(), kTol);
}

}  // namespace
}  // namespace cannula::kinematics
