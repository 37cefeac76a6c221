#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "cannula/kinematics/jacobian.h"
#include "cannula/kinematics/kinematic_model.h"
#include "finite_difference.h"
#include "kinematics_test_util.h"

namespace cannula::kinematics {
namespace {

using test::curved;
using test::randomConfiguration;

// Central differences: truncation ~ h^2 |P'''|, rounding ~ 1e-16 |P| / h;
// with h = 1e-5 and lengths up to ~20 both stay far below this.
constexpr double kStep = 1e-5;
constexpr double kTol = 1e-6;

// The paper's three tubes, a mix with straight tubes, and a single straight
// tube, at a tilted base so no axis is special.
std::vector<CircularArcModel> models() {
  const BasePose tilted =
      BasePose::fromDirection({1.0, -2.0, 0.5}, Eigen::Vector3d(0.3, -0.4, 0.87));
  const Eigen::Vector3d ref(1, 0, 0);
  const BasePose upright = BasePose::fromDirection({10, 10, 0}, {0, 0, 1}, &ref);
  return {CircularArcModel({curved(10), curved(5), curved(2)}, upright),
          CircularArcModel({curved(10), curved(5), curved(2)}, tilted),
          CircularArcModel({Tube{}, curved(4), Tube{}, curved(1.5)}, tilted),
          CircularArcModel({Tube{}}, tilted)};
}

void expectMatrixNear(const Eigen::MatrixXd& analytic, const Eigen::MatrixXd& numeric, double tol) {
  ASSERT_EQ(analytic.rows(), numeric.rows());
  ASSERT_EQ(analytic.cols(), numeric.cols());
  for (Eigen::Index r = 0; r < analytic.rows(); ++r)
    for (Eigen::Index c = 0; c < analytic.cols(); ++c)
      EXPECT_NEAR(analytic(r, c), numeric(r, c), tol) << "entry (" << r << ", " << c << ")";
}

TEST(Jacobian, TipMatchesCentralDifferences) {
  std::mt19937_64 rng(11);
  for (const CircularArcModel& model : models()) {
    for (int trial = 0; trial < 25; ++trial) {
      const Configuration q = randomConfiguration(model, rng);
      const PointJacobian J = BackboneJacobian(model.backbone(q)).tip();
      const Eigen::MatrixXd numeric = test::centralJacobian(
          [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return model.tip(x); }, q, kStep);
      expectMatrixNear(J, numeric, kTol);
    }
  }
}

TEST(Jacobian, SamplePointsMatchCentralDifferences) {
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (const CircularArcModel& model : models()) {
    for (int trial = 0; trial < 20; ++trial) {
      const Configuration q = randomConfiguration(model, rng);
      const BackboneJacobian jacobian(model.backbone(q));
      for (std::size_t arc = 0; arc < model.tubeCount(); ++arc) {
        for (double fraction : {0.0, unit(rng), 1.0}) {
          // The point at arc length fraction * l_arc along arc `arc`.
          auto point = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
            const Arc a = model.backbone(x).arcs()[arc];
            return a.point(fraction * a.length);
          };
          const Eigen::MatrixXd numeric = test::centralJacobian(point, q, kStep);
          expectMatrixNear(jacobian.point(arc, fraction), numeric, kTol);
        }
      }
    }
  }
}

TEST(Jacobian, ContractPointMatchesCentralDifferences) {
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (const CircularArcModel& model : models()) {
    for (int trial = 0; trial < 20; ++trial) {
      const Configuration q = randomConfiguration(model, rng);
      double s = unit(rng);
      // Keep the differenced point off arc ends, where h(q, s) has a kink in l.
      double total = 0.0;
      for (std::size_t i = 0; i < model.tubeCount(); ++i) total += q[2 * i];
      double end = 0.0;
      bool near_end = false;
      for (std::size_t i = 0; i < model.tubeCount(); ++i) {
        end += q[2 * i];
        near_end = near_end || std::abs(s * total - end) < 1e-3;
      }
      if (near_end) continue;
      const Eigen::MatrixXd numeric = test::centralJacobian(
          [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return model.backbone(x).pointAt(s); },
          q, kStep);
      expectMatrixNear(BackboneJacobian(model.backbone(q)).pointAt(s), numeric, kTol);
    }
  }
}

TEST(Jacobian, AddGradientIsTheTransposedProduct) {
  std::mt19937_64 rng(14);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (const CircularArcModel& model : models()) {
    const Configuration q = randomConfiguration(model, rng);
    const BackboneJacobian jacobian(model.backbone(q));
    for (std::size_t arc = 0; arc < model.tubeCount(); ++arc) {
      const double fraction = 0.5 * (unit(rng) + 1.0);
      const Eigen::Vector3d g(unit(rng), unit(rng), unit(rng));
      Eigen::VectorXd out = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(model.dof()), 0.25);
      jacobian.addGradient(arc, fraction, g, out);
      const Eigen::VectorXd expected = Eigen::VectorXd::Constant(out.size(), 0.25) +
                                       jacobian.point(arc, fraction).transpose() * g;
      expectMatrixNear(out, expected, 1e-12);
    }
  }
}

// A force/moment sum over several points of one arc, plus their own motion
// along it, gives the same as adding each point's gradient.
TEST(Jacobian, WrenchSumsPointGradients) {
  std::mt19937_64 rng(16);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (const CircularArcModel& model : models()) {
    const Configuration q = randomConfiguration(model, rng);
    const Backbone backbone = model.backbone(q);
    const BackboneJacobian jacobian(backbone);
    const auto n = static_cast<Eigen::Index>(model.dof());
    for (std::size_t arc = 0; arc < model.tubeCount(); ++arc) {
      Eigen::VectorXd expected = Eigen::VectorXd::Zero(n), out = Eigen::VectorXd::Zero(n);
      Eigen::Vector3d force = Eigen::Vector3d::Zero(), moment = Eigen::Vector3d::Zero();
      double own = 0.0;
      for (double fraction : {0.0, 0.3, 0.8, 1.0}) {
        const Eigen::Vector3d g(unit(rng), unit(rng), unit(rng));
        jacobian.addGradient(arc, fraction, g, expected);
        const Arc& a = backbone.arcs()[arc];
        const Eigen::Vector3d p = a.point(fraction * a.length);
        force += g;
        moment += p.cross(g);
        own += fraction * g.dot(a.frame(fraction * a.length).col(2));
      }
      jacobian.addWrench(arc, force, moment, out);
      out[static_cast<Eigen::Index>(2 * arc)] += own;
      expectMatrixNear(out, expected, 1e-10);
    }
  }
}

TEST(Jacobian, TipIsTheLastArcsEnd) {
  std::mt19937_64 rng(15);
  for (const CircularArcModel& model : models()) {
    const Configuration q = randomConfiguration(model, rng);
    const BackboneJacobian jacobian(model.backbone(q));
    expectMatrixNear(jacobian.tip(), jacobian.point(model.tubeCount() - 1, 1.0), 1e-12);
  }
}

// Turning every tube by the same angle turns the whole robot about z_B
// through the base: the rotation columns sum to z_B x (tip - base). At the
// contract's test vector (tip (15, 0, 5)) that is (0, 15, 0). Lengthening the
// inner tube moves the tip along its end tangent: two quarter turns (radius
// 10, then 5) point it along -z.
TEST(Jacobian, ContractVectorAnalyticColumns) {
  const Eigen::Vector3d ref(1, 0, 0);
  const CircularArcModel model({curved(10), curved(5)},
                               BasePose::fromDirection({0, 0, 0}, {0, 0, 1}, &ref));
  Configuration q(4);
  q << 5 * kPi, 0.0, 2.5 * kPi, 0.0;
  const PointJacobian J = BackboneJacobian(model.backbone(q)).tip();
  const Eigen::Vector3d spin = J.col(1) + J.col(3);
  EXPECT_NEAR(spin.x(), 0.0, 1e-12);
  EXPECT_NEAR(spin.y(), 15.0, 1e-12);
  EXPECT_NEAR(spin.z(), 0.0, 1e-12);
  EXPECT_NEAR(J(0, 2), 0.0, 1e-12);
  EXPECT_NEAR(J(1, 2), 0.0, 1e-12);
  EXPECT_NEAR(J(2, 2), -1.0, 1e-12);
}

}  // namespace
}  // namespace cannula::kinematics
