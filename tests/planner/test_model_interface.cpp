// The planner sees the kinematic model only through its interface (issue
// 11): a model's capabilities, not its type, choose closed-form derivatives
// or finite differences, and a cost evaluation with a warm workspace
// allocates nothing.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <random>
#include <string>

#include "cannula/evaluation/problem.h"
#include "cannula/geometry/sphere.h"
#include "cannula/planner/cost.h"
#include "kinematics_test_util.h"

// Counting malloc, calloc and realloc of the whole test binary (operator new
// and Eigen's heap both end in malloc): glibc's own allocator stays in charge
// through its __libc_* entry points. Not under sanitizers, which replace
// malloc themselves.
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
#define CANNULA_COUNTS_MALLOC 1
namespace {
std::atomic<long> g_allocations{0};
}  // namespace
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* pointer, std::size_t size);
void* malloc(std::size_t size) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(count, size);
}
void* realloc(void* pointer, std::size_t size) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(pointer, size);
}
}
#endif

namespace cannula::planner {
namespace {

using test::curved;
using test::OpaqueModel;
using test::randomConfiguration;

using evaluation::loadProblem;
using evaluation::Problem;

using geometry::ObstacleSet;
using geometry::Sphere;
using kinematics::BasePose;
using kinematics::CircularArcModel;
using kinematics::Configuration;
using kinematics::KinematicModel;
using kinematics::Tube;

constexpr double kSpacing = 0.5;
constexpr double kEps = 0.01;
const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

BasePose upright() {
  const Eigen::Vector3d ref(1, 0, 0);
  return BasePose::fromDirection({10, 10, 0}, {0, 0, 1}, &ref);
}

ObstacleSet paperLikeSpheres() {
  return ObstacleSet({std::make_shared<Sphere>(Eigen::Vector3d(10.0, 10.5, 6.0), 1.6),
                      std::make_shared<Sphere>(Eigen::Vector3d(13.5, 8.0, 9.0), 2.0),
                      std::make_shared<Sphere>(Eigen::Vector3d(6.5, 12.5, 10.0), 2.2),
                      std::make_shared<Sphere>(Eigen::Vector3d(11.0, 14.0, 13.0), 1.8),
                      std::make_shared<Sphere>(Eigen::Vector3d(7.0, 6.5, 14.5), 2.0),
                      std::make_shared<Sphere>(Eigen::Vector3d(14.0, 12.5, 4.0), 1.5)});
}

// Every member forwarded, capabilities included, but not a CircularArcModel:
// the planner must treat it exactly as the model it wraps.
class ForwardingModel final : public KinematicModel {
 public:
  explicit ForwardingModel(const KinematicModel& inner) : inner_(inner) {}
  std::size_t tubeCount() const override { return inner_.tubeCount(); }
  const Tube& tube(std::size_t i) const override { return inner_.tube(i); }
  const BasePose& base() const override { return inner_.base(); }
  kinematics::Backbone backbone(const Configuration& q) const override {
    return inner_.backbone(q);
  }
  std::unique_ptr<Workspace> makeWorkspace() const override { return inner_.makeWorkspace(); }
  void backbone(const Configuration& q, Workspace& workspace,
                kinematics::Backbone& out) const override {
    inner_.backbone(q, workspace, out);
  }
  bool hasAnalyticJacobian() const override { return inner_.hasAnalyticJacobian(); }
  const kinematics::BackboneDerivatives* derivatives(const Configuration& q,
                                                     const kinematics::Backbone& backbone,
                                                     Workspace& workspace) const override {
    return inner_.derivatives(q, backbone, workspace);
  }
  void tipAndJacobian(const Configuration& q, double length_scale, Workspace& workspace,
                      Eigen::Vector3d& tip, kinematics::PointJacobian& J) const override {
    inner_.tipAndJacobian(q, length_scale, workspace, tip, J);
  }

 private:
  const KinematicModel& inner_;
};

// With and without a workspace, with and without a closed form: the same
// numbers, bit for bit, however often the workspace is reused.
TEST(CostWorkspace, GivesTheSameNumbersAsWithout) {
  const CircularArcModel model({curved(10), curved(5), curved(2)}, upright());
  const OpaqueModel opaque(model);
  const ObstacleSet obstacles = paperLikeSpheres();
  std::mt19937_64 rng(41);
  for (const KinematicModel* m :
       {static_cast<const KinematicModel*>(&model), static_cast<const KinematicModel*>(&opaque)}) {
    const CostFunction cost(*m, obstacles, kSpacing, kEps);
    CostFunction::Workspace workspace = cost.makeWorkspace();
    Eigen::VectorXd g_ws, g;
    for (int k = 0; k < 20; ++k) {
      const Configuration q = randomConfiguration(3, rng);
      EXPECT_EQ(cost.cost(q, workspace), cost.cost(q));
      EXPECT_EQ(cost.evaluate(q, &g_ws, workspace), cost.evaluate(q, &g));
      EXPECT_EQ(g_ws, g);
      EXPECT_EQ(cost.evaluate(q, nullptr, workspace), cost.cost(q));
    }
  }
}

// The capability, not the type, picks the closed form: a forwarding model
// gives the circular-arc model's gradient bit for bit; one without the
// capability gets central differences, equal within their error.
TEST(CostGradient, CapabilityNotTypeChoosesTheClosedForm) {
  const CircularArcModel model({curved(10), curved(5), curved(2)}, upright());
  const ForwardingModel forwarding(model);
  const OpaqueModel opaque(model);
  const ObstacleSet obstacles = paperLikeSpheres();
  const CostFunction direct(model, obstacles, kSpacing, kEps);
  const CostFunction forwarded(forwarding, obstacles, kSpacing, kEps);
  const CostFunction numeric(opaque, obstacles, kSpacing, kEps);
  Configuration q(6);
  q << 4.1, 4.2, 2.3, 3.4, 1.7, 5.0;
  ASSERT_LT(direct.cost(q), 5.0);  // clear of the spheres: moderate slopes
  Eigen::VectorXd a, f, n;
  const double va = direct.evaluate(q, &a);
  EXPECT_EQ(forwarded.evaluate(q, &f), va);
  EXPECT_EQ(f, a);
  EXPECT_NEAR(numeric.evaluate(q, &n), va, 1e-12 * va);
  ASSERT_EQ(n.size(), a.size());
  for (Eigen::Index i = 0; i < q.size(); ++i)
    EXPECT_NEAR(n[i], a[i], 1e-5 * std::max(1.0, a.norm())) << "coordinate " << i;
}

#ifdef CANNULA_COUNTS_MALLOC
// A heap allocation the optimiser cannot remove, to check the counter works.
const void* volatile g_sink = nullptr;

template <class F>
long allocationsOf(F&& f) {
  const long before = g_allocations.load();
  f();
  return g_allocations.load() - before;
}

TEST(CostWorkspace, WarmEvaluationAllocatesNothing) {
  const CircularArcModel model({curved(10), curved(5), curved(2)}, upright());
  Configuration q(6), longest(6);
  q << 4.1, 4.2, 2.3, 3.4, 1.7, 5.0;
  longest << 12.0, 1.0, 12.0, 2.0, 12.0, 3.0;
  // The counter is live: it sees the library's std::vector (operator new)
  // and an Eigen heap vector.
  EXPECT_GE(allocationsOf([&] { g_sink = model.backbone(q).arcs().data(); }), 1);
  EXPECT_GE(allocationsOf([] {
              Eigen::VectorXd v = Eigen::VectorXd::Zero(100);
              g_sink = v.data();
            }),
            1);

  const ObstacleSet obstacles = paperLikeSpheres();
  const CostFunction cost(model, obstacles, kSpacing, kEps);
  CostFunction::Workspace workspace = cost.makeWorkspace();
  Eigen::VectorXd gradient(6);
  // Warm up with the most samples per arc, then evaluate elsewhere.
  cost.evaluate(longest, &gradient, workspace);
  cost.cost(longest, workspace);
  double value = 0.0;
  EXPECT_EQ(allocationsOf([&] { value = cost.evaluate(q, &gradient, workspace); }), 0);
  EXPECT_EQ(allocationsOf([&] { value += cost.cost(q, workspace); }), 0);
  EXPECT_EQ(allocationsOf([&] { value += cost.evaluate(longest, &gradient, workspace); }), 0);
  EXPECT_TRUE(std::isfinite(value));
  // Without a workspace the same evaluation does allocate (the counter is live).
  EXPECT_GT(allocationsOf([&] { value = cost.evaluate(q, &gradient); }), 0);
}
#endif

PlannerOptions sqpOptions(const Problem& problem) {
  PlannerOptions o = problem.scene.planner;
  o.method = planner::Method::kSqp;
  return o;
}

// SQP through the interface: a forwarding model plans bit for bit as the
// circular-arc model; a model without closed forms (central differences of
// the cost and of the tip) still reaches every example target with a valid
// plan (its restarts may settle in other local minima, so its cost is not
// compared).
TEST(SqpPlanner, ModelsPlanThroughTheInterface) {
  const auto problem = loadProblem(kExample);
  const ForwardingModel forwarding(problem->model);
  const OpaqueModel opaque(problem->model);
  const PlannerOptions options = sqpOptions(*problem);
  const Planner direct(problem->model, problem->obstacles, problem->scene.clearance, options);
  const Planner forwarded(forwarding, problem->obstacles, problem->scene.clearance, options);
  const Planner numeric(opaque, problem->obstacles, problem->scene.clearance, options);
  for (const Eigen::Vector3d& target : problem->scene.targets) {
    const PlanResult a = direct.plan(target), f = forwarded.plan(target), n = numeric.plan(target);
    ASSERT_TRUE(a.success()) << a.reason;
    EXPECT_EQ(f.q, a.q);
    EXPECT_EQ(f.cost, a.cost);
    EXPECT_EQ(f.evaluations, a.evaluations);
    EXPECT_EQ(f.valid_restarts, a.valid_restarts);
    ASSERT_TRUE(n.success()) << n.reason;
    EXPECT_LE(n.tip_error, options.tolerance);
    EXPECT_EQ(n.method, planner::Method::kSqp);
  }
}

}  // namespace
}  // namespace cannula::planner
