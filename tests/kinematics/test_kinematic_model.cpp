// The kinematic model's capabilities behind the interface (issue 11): the
// capability query, closed-form derivatives against central differences,
// the central-difference default of a model without them, and in-place
// backbones through a workspace.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>

#include "cannula/kinematics/jacobian.h"
#include "cannula/kinematics/kinematic_model.h"
#include "finite_difference.h"
#include "kinematics_test_util.h"

namespace cannula::kinematics {
namespace {

using test::curved;
using test::OpaqueModel;
using test::randomConfiguration;

constexpr double kStep = 1e-5;
constexpr double kTol = 1e-6;

std::vector<CircularArcModel> models() {
  const BasePose tilted =
      BasePose::fromDirection({1.0, -2.0, 0.5}, Eigen::Vector3d(0.3, -0.4, 0.87));
  const Eigen::Vector3d ref(1, 0, 0);
  const BasePose upright = BasePose::fromDirection({10, 10, 0}, {0, 0, 1}, &ref);
  return {CircularArcModel({curved(10), curved(5), curved(2)}, upright),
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

TEST(KinematicModelCapabilities, CircularArcModelAnswersClosedForms) {
  const CircularArcModel model({curved(10), curved(5)}, BasePose{});
  EXPECT_TRUE(model.hasAnalyticJacobian());
  const auto workspace = model.makeWorkspace();
  Configuration q(4);
  q << 3.0, 0.5, 2.0, 1.5;
  const Backbone backbone = model.backbone(q);
  const BackboneDerivatives* d = model.derivatives(q, backbone, *workspace);
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->dof(), model.dof());
}

TEST(KinematicModelCapabilities, DefaultsReportNoClosedForm) {
  const CircularArcModel inner({curved(10), curved(5)}, BasePose{});
  const OpaqueModel model(inner);
  EXPECT_FALSE(model.hasAnalyticJacobian());
  const auto workspace = model.makeWorkspace();
  ASSERT_NE(workspace, nullptr);
  Configuration q(4);
  q << 3.0, 0.5, 2.0, 1.5;
  EXPECT_EQ(model.derivatives(q, model.backbone(q), *workspace), nullptr);
}

// The closed-form tip Jacobian against central differences of the tip.
TEST(KinematicModelCapabilities, TipJacobianMatchesCentralDifferences) {
  std::mt19937_64 rng(31);
  for (const CircularArcModel& model : models()) {
    const auto workspace = model.makeWorkspace();
    for (int k = 0; k < 20; ++k) {
      const Configuration q = randomConfiguration(model, rng);
      const Eigen::MatrixXd numeric = test::centralJacobian(
          [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return model.tip(x); }, q, kStep);
      expectMatrixNear(model.tipJacobian(q, 1.0), numeric, kTol);
      Eigen::Vector3d tip;
      PointJacobian J;
      model.tipAndJacobian(q, 1.0, *workspace, tip, J);
      EXPECT_EQ(tip, model.tip(q));
      EXPECT_EQ(J, model.tipJacobian(q, 1.0));
    }
  }
}

// A model without a closed form differences its tip: 1e-4 * length_scale in
// lengths, 1e-6 rad in rotations; within those steps' truncation and
// rounding of the closed form.
TEST(KinematicModelCapabilities, DefaultTipJacobianIsCentralDifferences) {
  std::mt19937_64 rng(32);
  for (const CircularArcModel& inner : models()) {
    const OpaqueModel model(inner);
    const auto workspace = model.makeWorkspace();
    for (int k = 0; k < 20; ++k) {
      const Configuration q = randomConfiguration(model, rng);
      Eigen::Vector3d tip;
      PointJacobian J;
      model.tipAndJacobian(q, 0.5, *workspace, tip, J);
      EXPECT_EQ(tip, inner.tip(q));
      expectMatrixNear(J, inner.tipJacobian(q, 0.5), 1e-6);
      // Exactly the central differences of the stated steps.
      Configuration x = q;
      for (Eigen::Index i = 0; i < q.size(); ++i) {
        const double h = i % 2 == 0 ? 1e-4 * 0.5 : 1e-6;
        x[i] = q[i] + h;
        const Eigen::Vector3d hi = inner.tip(x);
        x[i] = q[i] - h;
        const Eigen::Vector3d lo = inner.tip(x);
        x[i] = q[i];
        EXPECT_EQ(J.col(i), (hi - lo) / (2.0 * h)) << "column " << i;
      }
    }
  }
}

// Through the interface: d l_arc / d q and the sum of sample gradients
// against central differences of the arc lengths and of sum_k g_k . P_k(q)
// (fixed g_k, points at fixed fractions of their arc).
TEST(KinematicModelCapabilities, DerivativesMatchCentralDifferences) {
  std::mt19937_64 rng(33);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (const CircularArcModel& model : models()) {
    const auto workspace = model.makeWorkspace();
    for (int k = 0; k < 10; ++k) {
      const Configuration q = randomConfiguration(model, rng);
      const Backbone backbone = model.backbone(q);
      const BackboneDerivatives* d = model.derivatives(q, backbone, *workspace);
      ASSERT_NE(d, nullptr);
      for (std::size_t arc = 0; arc < backbone.arcs().size(); ++arc) {
        Eigen::VectorXd analytic = Eigen::VectorXd::Zero(q.size());
        d->addLengthGradient(arc, 2.5, analytic);
        const Eigen::VectorXd numeric = test::centralGradient(
            [&](const Eigen::VectorXd& x) { return 2.5 * model.backbone(x).arcs()[arc].length; }, q,
            kStep);
        expectMatrixNear(analytic, numeric, kTol);

        std::vector<ArcSample> samples(4);
        for (std::size_t j = 0; j < samples.size(); ++j) {
          const Arc& a = backbone.arcs()[arc];
          samples[j].fraction = static_cast<double>(j) / 3.0;
          samples[j].p_W = a.point(samples[j].fraction * a.length);
          samples[j].tangent_W = a.frame(samples[j].fraction * a.length).col(2);
          samples[j].g_W = Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
        }
        Eigen::VectorXd summed = Eigen::VectorXd::Zero(q.size());
        d->addSampleGradients(arc, samples.data(), samples.size(), summed);
        const Eigen::VectorXd expected = test::centralGradient(
            [&](const Eigen::VectorXd& x) {
              const Backbone moved = model.backbone(x);
              const Arc& a = moved.arcs()[arc];
              double sum = 0.0;
              for (const ArcSample& s : samples) sum += s.g_W.dot(a.point(s.fraction * a.length));
              return sum;
            },
            q, kStep);
        expectMatrixNear(summed, expected, 1e-5);
        // And the same as the transposed products with point().
        Eigen::VectorXd products = Eigen::VectorXd::Zero(q.size());
        for (const ArcSample& s : samples)
          products += d->point(arc, s.fraction).transpose() * s.g_W;
        expectMatrixNear(summed, products, 1e-9);
      }
    }
  }
}

// backbone(q, workspace, out) is backbone(q) exactly, whatever `out` held.
TEST(KinematicModelWorkspace, InPlaceBackboneEqualsBackbone) {
  std::mt19937_64 rng(34);
  for (const CircularArcModel& model : models()) {
    const auto workspace = model.makeWorkspace();
    Backbone out;
    for (int k = 0; k < 10; ++k) {
      const Configuration q = randomConfiguration(model, rng);
      model.backbone(q, *workspace, out);
      const Backbone expected = model.backbone(q);
      ASSERT_EQ(out.arcs().size(), expected.arcs().size());
      for (std::size_t i = 0; i < out.arcs().size(); ++i) {
        EXPECT_EQ(out.arcs()[i].R_WS, expected.arcs()[i].R_WS);
        EXPECT_EQ(out.arcs()[i].p_WS, expected.arcs()[i].p_WS);
        EXPECT_EQ(out.arcs()[i].curvature, expected.arcs()[i].curvature);
        EXPECT_EQ(out.arcs()[i].length, expected.arcs()[i].length);
      }
      EXPECT_EQ(out.tip(), expected.tip());
      EXPECT_EQ(out.tipFrame(), expected.tipFrame());
      EXPECT_EQ(out.totalLength(), expected.totalLength());

      std::vector<BackbonePoint> points(3);  // stale contents are replaced
      out.sample(0.7, points);
      const std::vector<BackbonePoint> fresh = expected.sample(0.7);
      ASSERT_EQ(points.size(), fresh.size());
      for (std::size_t j = 0; j < points.size(); ++j) {
        EXPECT_EQ(points[j].p_W, fresh[j].p_W);
        EXPECT_EQ(points[j].arc, fresh[j].arc);
        EXPECT_EQ(points[j].weight, fresh[j].weight);
      }
    }
  }
}

// The default in-place backbone of a model that only gives backbone(q).
TEST(KinematicModelWorkspace, DefaultInPlaceBackboneAssigns) {
  const CircularArcModel inner({curved(10), curved(5), curved(2)}, BasePose{});
  const OpaqueModel model(inner);
  const auto workspace = model.makeWorkspace();
  Configuration q(6);
  q << 4.0, 0.1, 3.0, 2.0, 1.0, 5.0;
  Backbone out;
  static_cast<const KinematicModel&>(model).backbone(q, *workspace, out);
  EXPECT_EQ(out.tip(), inner.tip(q));
  EXPECT_EQ(out.arcs().size(), 3u);
}

// A configuration of the wrong size is refused at every entry point, in
// every build type (an assert would let a Release build read past q).
TEST(KinematicModelArguments, WrongConfigurationSizesAreRefusedWithTheSizes) {
  const CircularArcModel model({curved(10), curved(5), curved(2)},
                               BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  for (const Eigen::Index n : {0, 4, 5, 7}) {
    const Configuration q = Configuration::Constant(n, 1.0);
    try {
      model.backbone(q);
      FAIL() << "a configuration of " << n << " values was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()),
                "CircularArcModel::backbone: a configuration of " + std::to_string(n) +
                    " values, expected 6 (a length and a rotation per tube)");
    }
    EXPECT_THROW(model.tip(q), std::invalid_argument);
  }
  Configuration q = Configuration::Zero(6);
  length(q, 1) = 2.5;
  rotation(q, 2) = 0.5;
  EXPECT_EQ(q[lengthIndex(1)], 2.5);
  EXPECT_EQ(q[3], 0.0);
  EXPECT_EQ(q[rotationIndex(2)], 0.5);
  EXPECT_EQ(q[5], 0.5);
  const BackboneJacobian jacobian(model.backbone(q));
  EXPECT_THROW(jacobian.point(3, 0.5), std::out_of_range);
  Eigen::VectorXd short_gradient = Eigen::VectorXd::Zero(4);
  EXPECT_THROW(jacobian.addGradient(0, 0.5, Eigen::Vector3d::UnitX(), short_gradient),
               std::invalid_argument);
}

}  // namespace
}  // namespace cannula::kinematics
