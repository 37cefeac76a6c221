#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include "cannula/geometry/sphere.h"
#include "cannula/planner/cost.h"
#include "finite_difference.h"
#include "kinematics_test_util.h"

namespace cannula::planner {
namespace {

using test::curved;
using test::OpaqueModel;
using test::randomConfiguration;

using geometry::ObstacleSet;
using geometry::Sphere;
using kinematics::BasePose;
using kinematics::CircularArcModel;
using kinematics::Configuration;
using kinematics::Tube;

constexpr double kSpacing = 0.5;
constexpr double kEps = 0.01;
constexpr double kStep = 1e-6;

// A box's signed distance (exact outside and inside), without a gradient:
// exercises the central-difference fallback for obstacles that give none.
class GradientFreeBox final : public geometry::Obstacle {
 public:
  GradientFreeBox(const Eigen::Vector3d& center, const Eigen::Vector3d& half)
      : center_(center), half_(half) {}
  double signedDistance(const Eigen::Vector3d& p) const override {
    const Eigen::Vector3d q = (p - center_).cwiseAbs() - half_;
    return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
  }
  geometry::Aabb bounds() const override { return {center_ - half_, center_ + half_}; }
  geometry::ObstacleKind kind() const override { return geometry::ObstacleKind::kOther; }

 private:
  Eigen::Vector3d center_, half_;
};

ObstacleSet paperLikeSpheres() {
  // The example scene's six spheres (cm), start at (10, 10, 0) pointing +z.
  return ObstacleSet({std::make_shared<Sphere>(Eigen::Vector3d(10.0, 10.5, 6.0), 1.6),
                      std::make_shared<Sphere>(Eigen::Vector3d(13.5, 8.0, 9.0), 2.0),
                      std::make_shared<Sphere>(Eigen::Vector3d(6.5, 12.5, 10.0), 2.2),
                      std::make_shared<Sphere>(Eigen::Vector3d(11.0, 14.0, 13.0), 1.8),
                      std::make_shared<Sphere>(Eigen::Vector3d(7.0, 6.5, 14.5), 2.0),
                      std::make_shared<Sphere>(Eigen::Vector3d(14.0, 12.5, 4.0), 1.5)});
}

BasePose upright() {
  const Eigen::Vector3d ref(1, 0, 0);
  return BasePose::fromDirection({10, 10, 0}, {0, 0, 1}, &ref);
}

// True when a central difference of step kStep in some length crosses a
// change of that arc's sample count (where the slope of the cost jumps).
bool nearCountChange(const Configuration& q, std::size_t tubes) {
  for (std::size_t i = 0; i < tubes; ++i) {
    const double r = q[2 * i] / kSpacing;
    if (std::abs(r - std::round(r)) * kSpacing < 1e2 * kStep) return true;
  }
  return false;
}

// Each entry within a relative 1e-5 of the gradient's size (central
// differences of step 1e-6 on costs of order 1 leave ~1e-9 of noise).
void expectGradientNear(const CostFunction& cost, const Configuration& q) {
  Eigen::VectorXd analytic;
  const double value = cost.evaluate(q, &analytic);
  EXPECT_NEAR(value, cost.cost(q), 1e-12 * std::max(1.0, std::abs(value)));
  const Eigen::VectorXd numeric =
      test::centralGradient([&](const Eigen::VectorXd& x) { return cost.cost(x); }, q, kStep);
  ASSERT_EQ(analytic.size(), numeric.size());
  const double scale = std::max(1.0, numeric.norm());
  for (Eigen::Index i = 0; i < q.size(); ++i)
    EXPECT_NEAR(analytic[i], numeric[i], 1e-5 * scale)
        << "coordinate " << i << " at q = " << q.transpose();
}

TEST(BarrierDerivative, MatchesCentralDifferences) {
  for (double d : {3.0, 0.5, 0.02, 0.005, -0.3}) {
    const double numeric =
        (barrierPotential(d + 1e-7, kEps) - barrierPotential(d - 1e-7, kEps)) / 2e-7;
    EXPECT_NEAR(barrierDerivative(d, kEps), numeric, 1e-5 * std::abs(numeric)) << "d = " << d;
  }
}

TEST(CostGradient, PaperTubesAmongSpheres) {
  const CircularArcModel model({curved(10), curved(5), curved(2)}, upright());
  const ObstacleSet obstacles = paperLikeSpheres();
  const CostFunction cost(model, obstacles, kSpacing, kEps);
  std::mt19937_64 rng(21);
  int checked = 0;
  while (checked < 60) {
    const Configuration q = randomConfiguration(3, rng, 0.05, 12.0);
    if (nearCountChange(q, 3)) continue;
    expectGradientNear(cost, q);
    ++checked;
  }
}

TEST(CostGradient, StraightAndCurvedTubesWithMinimumLengths) {
  std::vector<Tube> tubes = {Tube{}, curved(4), Tube{}, curved(1.5)};
  tubes[0].min_length = 1.0;
  tubes[2].min_length = 0.7;
  const CircularArcModel model(tubes,
                               BasePose::fromDirection({9, 9, 1}, Eigen::Vector3d(0.2, 0.1, 1.0)));
  const ObstacleSet obstacles = paperLikeSpheres();
  const CostFunction cost(model, obstacles, kSpacing, kEps);
  std::mt19937_64 rng(22);
  int checked = 0;
  while (checked < 40) {
    Configuration q = randomConfiguration(4, rng, 0.05, 8.0);
    q[0] = std::max(q[0], tubes[0].min_length);
    q[4] = std::max(q[4], tubes[2].min_length);
    if (nearCountChange(q, 4)) continue;
    expectGradientNear(cost, q);
    ++checked;
  }
}

// Arcs running through spheres: the barrier's linear part (d < eps) and
// negative distances.
TEST(CostGradient, InsideObstacles) {
  const CircularArcModel model({Tube{}, curved(5)}, upright());
  const ObstacleSet obstacles({std::make_shared<Sphere>(Eigen::Vector3d(10.2, 10.1, 3.0), 1.5),
                               std::make_shared<Sphere>(Eigen::Vector3d(11.0, 10.0, 7.0), 1.0)});
  const CostFunction cost(model, obstacles, kSpacing, kEps);
  Configuration q(4);
  q << 5.3, 0.4, 3.1, 0.2;
  const auto points = model.backbone(q).sample(kSpacing);
  bool inside = false;
  for (const auto& p : points) inside = inside || obstacles[0].signedDistance(p.p_W) < 0.0;
  ASSERT_TRUE(inside);
  expectGradientNear(cost, q);
}

TEST(CostGradient, ObstacleWithoutGradientUsesDifferences) {
  const CircularArcModel model({curved(10), curved(5), curved(2)}, upright());
  const ObstacleSet obstacles({std::make_shared<GradientFreeBox>(Eigen::Vector3d(12.0, 9.0, 7.0),
                                                                 Eigen::Vector3d(1.0, 2.0, 1.5)),
                               std::make_shared<Sphere>(Eigen::Vector3d(8.0, 11.0, 9.0), 1.0)});
  const CostFunction cost(model, obstacles, kSpacing, kEps);
  std::mt19937_64 rng(23);
  int checked = 0;
  while (checked < 30) {
    const Configuration q = randomConfiguration(3, rng, 0.05, 10.0);
    if (nearCountChange(q, 3)) continue;
    expectGradientNear(cost, q);
    ++checked;
  }
}

// At l_i = 0 the arc has no samples; the gradient is the one-sided
// derivative, compared here with a forward difference (O(h) error).
TEST(CostGradient, ZeroLengthIsOneSided) {
  const CircularArcModel model({curved(10), curved(5), curved(2)}, upright());
  const ObstacleSet obstacles = paperLikeSpheres();
  const CostFunction cost(model, obstacles, kSpacing, kEps);
  Configuration q(6);
  q << 6.3, 1.0, 0.0, 2.0, 3.3, 4.0;
  Eigen::VectorXd analytic;
  cost.evaluate(q, &analytic);
  const double h = 1e-7;
  Configuration qp = q;
  qp[2] += h;
  const double forward = (cost.cost(qp) - cost.cost(q)) / h;
  EXPECT_NEAR(analytic[2], forward, 1e-4 * std::max(1.0, std::abs(forward)));
  // The other coordinates are smooth there: central differences in them.
  Eigen::VectorXd x = q;
  for (Eigen::Index i : {0, 1, 3, 5}) {
    x[i] = q[i] + kStep;
    const double hi = cost.cost(x);
    x[i] = q[i] - kStep;
    const double lo = cost.cost(x);
    x[i] = q[i];
    EXPECT_NEAR(analytic[i], (hi - lo) / (2 * kStep), 1e-5 * std::max(1.0, analytic.norm())) << i;
  }
}

TEST(CostGradient, ModelWithoutJacobianFallsBackToDifferences) {
  const CircularArcModel model({curved(10), curved(5), curved(2)}, upright());
  const OpaqueModel opaque(model);
  const ObstacleSet obstacles = paperLikeSpheres();
  const CostFunction analytic_cost(model, obstacles, kSpacing, kEps);
  const CostFunction numeric_cost(opaque, obstacles, kSpacing, kEps);
  Configuration q(6);
  q << 4.1, 4.2, 2.3, 3.4, 1.7, 5.0;
  // Clear of the spheres (the cost's slope is moderate), so a difference
  // step of 1e-4 * spacing is accurate.
  ASSERT_LT(analytic_cost.cost(q), 5.0);
  Eigen::VectorXd a, n;
  const double va = analytic_cost.evaluate(q, &a);
  const double vn = numeric_cost.evaluate(q, &n);
  EXPECT_NEAR(va, vn, 1e-12 * va);
  for (Eigen::Index i = 0; i < q.size(); ++i)
    EXPECT_NEAR(a[i], n[i], 1e-5 * std::max(1.0, a.norm()));
}

// The workspace keeps the last gradient evaluation's backbone and
// derivatives (the sqp solver's tip constraint reads them): they are the
// model's own tip and tip Jacobian at that q, and are gone after a cost-only
// call or with a model that has no closed form.
TEST(CostGradient, WorkspaceKeepsTheLastGradientEvaluationsDerivatives) {
  const CircularArcModel model({curved(10), curved(5), curved(2)}, upright());
  const ObstacleSet obstacles = paperLikeSpheres();
  const CostFunction cost(model, obstacles, kSpacing, kEps);
  CostFunction::Workspace workspace = cost.makeWorkspace();
  EXPECT_EQ(workspace.derivatives(), nullptr);
  std::mt19937_64 rng(5);
  Eigen::VectorXd g;
  for (int k = 0; k < 20; ++k) {
    const Configuration q = randomConfiguration(3, rng, 0.05, 12.0);
    cost.evaluate(q, &g, workspace);
    ASSERT_NE(workspace.derivatives(), nullptr);
    EXPECT_EQ(workspace.backbone().tip(), model.tip(q));
    EXPECT_EQ(workspace.derivatives()->tip(), model.tipJacobian(q, kSpacing));
    cost.cost(q, workspace);
    EXPECT_EQ(workspace.derivatives(), nullptr);
    cost.evaluate(q, &g, workspace);
    cost.evaluate(q, nullptr, workspace);
    EXPECT_EQ(workspace.derivatives(), nullptr);
  }
  const OpaqueModel opaque(model);
  const CostFunction numeric(opaque, obstacles, kSpacing, kEps);
  CostFunction::Workspace numeric_workspace = numeric.makeWorkspace();
  numeric.evaluate(randomConfiguration(3, rng, 0.05, 12.0), &g, numeric_workspace);
  EXPECT_EQ(numeric_workspace.derivatives(), nullptr);
}

// Without closed-form derivatives, the gradient's forward differences give
// the tip's Jacobian too (which the tip constraint would otherwise take
// again), from the same backbones, at the configuration whose backbone the
// workspace holds; both near the closed forms.
TEST(CostGradient, DifferencedGradientsGiveTheTipJacobianOfTheSameBackbones) {
  const CircularArcModel model({curved(10), curved(5), curved(2)}, upright());
  const OpaqueModel opaque(model);
  const ObstacleSet obstacles = paperLikeSpheres();
  const CostFunction cost(opaque, obstacles, kSpacing, kEps);
  CostFunction::Workspace workspace = cost.makeWorkspace();
  EXPECT_EQ(workspace.differencedTipJacobian(), nullptr);
  std::mt19937_64 rng(6);
  Eigen::VectorXd g;
  for (int k = 0; k < 20; ++k) {
    const Configuration q = randomConfiguration(3, rng, 0.05, 12.0);
    cost.evaluate(q, &g, workspace);
    ASSERT_NE(workspace.differencedTipJacobian(), nullptr);
    EXPECT_EQ(workspace.derivatives(), nullptr);
    EXPECT_EQ(workspace.backbone().tip(), opaque.tip(q));
    kinematics::PointJacobian forward(3, 6);
    for (Eigen::Index i = 0; i < 6; ++i) {
      Configuration x = q;
      const double h = kinematics::differenceStep(i, kSpacing);
      x[i] += h;
      forward.col(i) = (opaque.tip(x) - opaque.tip(q)) / h;
    }
    EXPECT_EQ(*workspace.differencedTipJacobian(), forward);
    EXPECT_LT((*workspace.differencedTipJacobian() - model.tipJacobian(q, kSpacing)).norm(), 1e-3);
    Eigen::VectorXd closed;
    const CostFunction exact(model, obstacles, kSpacing, kEps);
    exact.evaluate(q, &closed);
    EXPECT_LT((g - closed).norm(), 1e-3 * (1.0 + closed.norm())) << k;
    cost.cost(q, workspace);
    EXPECT_EQ(workspace.differencedTipJacobian(), nullptr);
    cost.evaluate(q, &g, workspace);
    cost.evaluate(q, nullptr, workspace);
    EXPECT_EQ(workspace.differencedTipJacobian(), nullptr);
    EXPECT_EQ(workspace.backbone().tip(), opaque.tip(q));
  }
  // Without obstacles the cost is 0 and takes no differences, but the
  // workspace still holds the backbone of q.
  const ObstacleSet none;
  const CostFunction empty(opaque, none, kSpacing, kEps);
  CostFunction::Workspace empty_workspace = empty.makeWorkspace();
  const Configuration q = randomConfiguration(3, rng, 0.05, 12.0);
  EXPECT_EQ(empty.evaluate(q, &g, empty_workspace), 0.0);
  EXPECT_EQ(empty_workspace.differencedTipJacobian(), nullptr);
  EXPECT_EQ(empty_workspace.backbone().tip(), opaque.tip(q));
}

// costAtMost is cost() to the bit when the cost is at most the bound, and
// infinity above it (used to rank the global stage's candidates).
TEST(CostGradient, CostAtMostIsTheCostOrInfinity) {
  const CircularArcModel model({curved(10), curved(5), curved(2)}, upright());
  const ObstacleSet obstacles = paperLikeSpheres();
  const CostFunction cost(model, obstacles, kSpacing, kEps);
  CostFunction::Workspace workspace = cost.makeWorkspace();
  std::mt19937_64 rng(8);
  for (int k = 0; k < 40; ++k) {
    const Configuration q = randomConfiguration(3, rng, 0.05, 12.0);
    const double c = cost.cost(q, workspace);
    ASSERT_TRUE(std::isfinite(c));
    EXPECT_EQ(cost.costAtMost(q, c, workspace), c);
    EXPECT_EQ(cost.costAtMost(q, 2.0 * c, workspace), c);
    EXPECT_EQ(cost.costAtMost(q, std::numeric_limits<double>::infinity(), workspace), c);
    EXPECT_EQ(cost.costAtMost(q, std::nextafter(c, 0.0), workspace),
              std::numeric_limits<double>::infinity());
    EXPECT_EQ(cost.costAtMost(q, 0.1 * c, workspace), std::numeric_limits<double>::infinity());
  }
}

TEST(CostGradient, NoObstaclesNoCost) {
  const CircularArcModel model({curved(10), curved(5)}, upright());
  const ObstacleSet none;
  const CostFunction cost(model, none, kSpacing, kEps);
  Configuration q(4);
  q << 3.0, 1.0, 2.0, 0.5;
  Eigen::VectorXd g;
  EXPECT_EQ(cost.evaluate(q, &g), 0.0);
  ASSERT_EQ(g.size(), 4);
  EXPECT_EQ(g.norm(), 0.0);
}

}  // namespace
}  // namespace cannula::planner
