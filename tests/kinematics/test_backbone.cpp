#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "cannula/core/math.h"
#include "cannula/kinematics/kinematic_model.h"

namespace cannula::kinematics {
namespace {

Tube curved(double r, double max_length = 1e9) {
  Tube t;
  t.curvature = 1.0 / r;
  t.max_length = max_length;
  return t;
}

CircularArcModel contractModel() {
  const Eigen::Vector3d ref(1, 0, 0);
  return CircularArcModel({curved(10), curved(5)},
                          BasePose::fromDirection({0, 0, 0}, {0, 0, 1}, &ref));
}

Configuration q4(double l1, double t1, double l2, double t2) {
  Configuration q(4);
  q << l1, t1, l2, t2;
  return q;
}

// CONTRACT section 1 test vectors.
TEST(Kinematics, ContractVectorInPlane) {
  const auto model = contractModel();
  const Eigen::Vector3d tip = model.tip(q4(5 * kPi, 0, 2.5 * kPi, 0));
  EXPECT_NEAR(tip.x(), 15.0, 1e-12);
  EXPECT_NEAR(tip.y(), 0.0, 1e-12);
  EXPECT_NEAR(tip.z(), 5.0, 1e-12);
}

TEST(Kinematics, ContractVectorRotated) {
  const auto model = contractModel();
  const Eigen::Vector3d tip = model.tip(q4(5 * kPi, kPi / 2, 2.5 * kPi, kPi / 2));
  EXPECT_NEAR(tip.x(), 0.0, 1e-12);
  EXPECT_NEAR(tip.y(), 15.0, 1e-12);
  EXPECT_NEAR(tip.z(), 5.0, 1e-12);
}

TEST(Kinematics, StraightTubesAddUpAlongDirection) {
  const Eigen::Vector3d dir = Eigen::Vector3d(1, 2, 2) / 3.0;
  CircularArcModel model({Tube{}, Tube{}}, BasePose::fromDirection({1, 1, 1}, dir));
  const Eigen::Vector3d tip = model.tip(q4(2.0, 1.0, 4.0, 5.0));
  EXPECT_NEAR((tip - (Eigen::Vector3d(1, 1, 1) + 6.0 * dir)).norm(), 0.0, 1e-12);
}

TEST(Kinematics, MixedStraightAndCurved) {
  // Straight 3 then a quarter circle of radius 2 bending toward x_B.
  const Eigen::Vector3d ref(1, 0, 0);
  CircularArcModel model({Tube{}, curved(2)}, BasePose::fromDirection({0, 0, 0}, {0, 0, 1}, &ref));
  const Eigen::Vector3d tip = model.tip(q4(3.0, 0.0, kPi, 0.0));
  EXPECT_NEAR((tip - Eigen::Vector3d(2, 0, 5)).norm(), 0.0, 1e-12);
}

TEST(Kinematics, DefaultReferenceIsLeastAlignedAxis) {
  // direction mostly along z and x: y has the smallest |dot|.
  const BasePose pose = BasePose::fromDirection({0, 0, 0}, {1, 0, 1});
  EXPECT_NEAR(pose.R_WB.col(0).dot(Eigen::Vector3d(0, 1, 0)), 1.0, 1e-12);
  // Ties go to x first: direction (0, 0, 1) has x and y tied at 0.
  const BasePose tie = BasePose::fromDirection({0, 0, 0}, {0, 0, 1});
  EXPECT_NEAR(tie.R_WB.col(0).dot(Eigen::Vector3d(1, 0, 0)), 1.0, 1e-12);
}

class RandomConfigurations : public ::testing::Test {
 protected:
  CircularArcModel model_{{curved(10), curved(5), curved(2)},
                          BasePose::fromDirection({1, 2, 3}, {0, 1, 1})};
  std::mt19937_64 rng_{42};
  Configuration draw() {
    std::uniform_real_distribution<double> len(0.0, 8.0), ang(0.0, 2 * kPi);
    Configuration q(6);
    for (int i = 0; i < 3; ++i) {
      q[2 * i] = len(rng_);
      q[2 * i + 1] = ang(rng_);
    }
    return q;
  }
};

TEST_F(RandomConfigurations, EndOfBackboneIsTip) {
  for (int n = 0; n < 100; ++n) {
    const Backbone b = model_.backbone(draw());
    EXPECT_NEAR((b.pointAt(1.0) - b.tip()).norm(), 0.0, 1e-12);
    EXPECT_NEAR((b.pointAt(0.0) - model_.base().p_WB).norm(), 0.0, 1e-12);
  }
}

TEST_F(RandomConfigurations, FramesStayOrthonormal) {
  for (int n = 0; n < 100; ++n) {
    const Backbone b = model_.backbone(draw());
    for (const Arc& arc : b.arcs()) {
      for (double f : {0.0, 0.3, 1.0}) {
        const Eigen::Matrix3d R = arc.frame(f * arc.length);
        EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
        EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
      }
    }
    const Eigen::Matrix3d R = b.tipFrame();
    EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  }
}

TEST_F(RandomConfigurations, ArcsJoinWithContinuousTangent) {
  for (int n = 0; n < 50; ++n) {
    const Backbone b = model_.backbone(draw());
    const auto& arcs = b.arcs();
    for (std::size_t i = 1; i < arcs.size(); ++i) {
      EXPECT_NEAR((arcs[i - 1].point(arcs[i - 1].length) - arcs[i].p_WS).norm(), 0.0, 1e-12);
      EXPECT_NEAR((arcs[i - 1].frame(arcs[i - 1].length).col(2) - arcs[i].R_WS.col(2)).norm(), 0.0,
                  1e-12);
    }
  }
}

TEST_F(RandomConfigurations, PointIsAtArcLength) {
  // The tangent is the derivative of the point with respect to arc length.
  for (int n = 0; n < 50; ++n) {
    const Backbone b = model_.backbone(draw());
    for (const Arc& arc : b.arcs()) {
      if (arc.length < 1e-3) continue;
      const double t = 0.4 * arc.length, h = 1e-6;
      const Eigen::Vector3d fd = (arc.point(t + h) - arc.point(t - h)) / (2 * h);
      EXPECT_NEAR((fd - arc.frame(t).col(2)).norm(), 0.0, 1e-8);
    }
  }
}

TEST_F(RandomConfigurations, SampledPolylineLengthConverges) {
  for (int n = 0; n < 20; ++n) {
    const Backbone b = model_.backbone(draw());
    double previous_gap = std::numeric_limits<double>::infinity();
    for (double spacing : {1.0, 0.5, 0.25, 0.125, 0.0625}) {
      const auto points = b.sample(spacing);
      double polyline = 0.0, weights = 0.0;
      for (std::size_t k = 0; k < points.size(); ++k) {
        weights += points[k].weight;
        if (k > 0) {
          const double step = (points[k].p_W - points[k - 1].p_W).norm();
          EXPECT_LE(step, spacing + 1e-12);
          polyline += step;
        }
      }
      EXPECT_NEAR(weights, b.totalLength(), 1e-9);
      const double gap = b.totalLength() - polyline;
      EXPECT_GE(gap, -1e-12);  // chords are never longer than arcs
      EXPECT_LE(gap, previous_gap + 1e-12);
      previous_gap = gap;
    }
    EXPECT_LT(previous_gap, 1e-3 * std::max(1.0, b.totalLength()));
  }
}

// The recurrence of ArcSteps against Arc::point / Arc::frame (sin and cos
// per point) over many steps and turns: off by rounding only.
TEST(ArcSteps, MatchesTheClosedFormOverManyStepsAndTurns) {
  Arc arc;
  arc.R_WS = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1.0, 2.0, 3.0).normalized()).toRotationMatrix();
  arc.p_WS = Eigen::Vector3d(1.0, -2.0, 3.0);
  for (const double curvature : {0.0, 1e-6, 0.05, 0.5, 3.0}) {
    arc.curvature = curvature;
    arc.length = 200.0;  // 0.5: about 16 turns
    const double h = arc.length / 1000.0;
    ArcSteps steps(arc, h);
    double worst_p = 0.0, worst_t = 0.0;
    for (int j = 0; j <= 1000; ++j, steps.next()) {
      const double t = h * j;
      worst_p = std::max(worst_p, (steps.point() - arc.point(t)).norm());
      worst_t = std::max(worst_t, (steps.tangent() - arc.frame(t).col(2)).norm());
    }
    // Scale: the arc's extent (length, or 2 radii once it turns).
    const double extent = curvature > 0.0 ? std::min(arc.length, 2.0 / curvature) : arc.length;
    EXPECT_LT(worst_p, 1e-11 * std::max(extent, 1.0)) << curvature;
    EXPECT_LT(worst_t, 1e-11) << curvature;
  }
}

TEST(Sampling, EveryArcEndIsASample) {
  const auto model = contractModel();
  const Backbone b = model.backbone(q4(1.3, 0.2, 0.7, 2.0));
  const auto points = b.sample(0.5);
  auto has = [&](const Eigen::Vector3d& p) {
    for (const auto& s : points)
      if ((s.p_W - p).norm() < 1e-12) return true;
    return false;
  };
  EXPECT_TRUE(has(b.arcs()[0].p_WS));
  EXPECT_TRUE(has(b.arcs()[1].p_WS));
  EXPECT_TRUE(has(b.tip()));
  EXPECT_EQ(points.size(), 1u + 3u + 2u);  // start, ceil(1.3/0.5) pieces, ceil(0.7/0.5) pieces
}

TEST(Sampling, ZeroLengthBackboneIsItsStart) {
  const auto model = contractModel();
  const auto points = model.backbone(q4(0, 1, 0, 2)).sample(0.5);
  ASSERT_EQ(points.size(), 1u);
  EXPECT_NEAR(points[0].weight, 1.0, 1e-15);
}

}  // namespace
}  // namespace cannula::kinematics
