// Planner speed (Google Benchmark): the "sqp" method against the paper's on
// the bundled example and on the paper's protocol (generated 6-sphere 20 cm
// environments). Each protocol run plans every target once and reports the
// median time per target, the success rate and the median plan cost as
// counters. Run by hand: build-X/tests/bench_planner [--benchmark_filter=...].
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "cannula/evaluation/paper_protocol.h"
#include "cannula/evaluation/problem.h"
#include "cannula/evaluation/statistics.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/sphere.h"
#include "cannula/io/scene.h"
#include "cannula/kinematics/cosserat_model.h"
#include "cannula/kinematics/kinematic_model.h"
#include "cannula/planner/cost.h"
#include "cannula/planner/validation.h"

namespace {

using namespace cannula;

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

// Plans every target once per iteration; counters per target.
void planAll(benchmark::State& state,
             const std::vector<std::unique_ptr<evaluation::Problem>>& problems,
             const std::string& method) {
  std::vector<double> times, costs;
  int success = 0, total = 0;
  for (auto _ : state) {
    times.clear();
    costs.clear();
    success = total = 0;
    for (const auto& problem : problems) {
      planner::PlannerOptions options = problem->scene.planner;
      options.method = planner::methodFromName(method);
      const planner::Planner p(problem->model, problem->obstacles, problem->scene.clearance,
                               options);
      for (const Eigen::Vector3d& target : io::batchTargets(problem->scene)) {
        const auto started = std::chrono::steady_clock::now();
        const planner::PlanResult plan = p.plan(target);
        times.push_back(
            std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count());
        ++total;
        if (plan.success()) {
          ++success;
          costs.push_back(plan.cost);
        }
        benchmark::DoNotOptimize(plan.q.data());
      }
    }
  }
  state.counters["targets"] = total;
  state.counters["median_ms"] = 1e3 * evaluation::median(times);
  state.counters["success_pct"] = total > 0 ? 100.0 * success / total : 0.0;
  state.counters["median_cost"] = evaluation::median(costs);
}

std::vector<std::unique_ptr<evaluation::Problem>> exampleProblems() {
  std::vector<std::unique_ptr<evaluation::Problem>> out;
  out.push_back(evaluation::loadProblem(kExample));
  return out;
}

// The paper's protocol: 5 environments of 6 random spheres, 10 targets each.
std::vector<std::unique_ptr<evaluation::Problem>> protocolProblems() {
  evaluation::PaperProtocolOptions options;
  options.seed = 1;
  options.environments = 5;
  options.targets = 10;
  std::vector<std::unique_ptr<evaluation::Problem>> out;
  for (const evaluation::PaperEnvironment& e : evaluation::paperEnvironments(options))
    out.push_back(std::make_unique<evaluation::Problem>(
        io::parseScene(evaluation::paperSceneJson(e, options), "/bench/" + e.name + ".json")));
  return out;
}

void BM_ExampleSqp(benchmark::State& state) { planAll(state, exampleProblems(), "sqp"); }
void BM_ExamplePaper(benchmark::State& state) { planAll(state, exampleProblems(), "paper"); }
void BM_ProtocolSqp(benchmark::State& state) { planAll(state, protocolProblems(), "sqp"); }
void BM_ProtocolPaper(benchmark::State& state) { planAll(state, protocolProblems(), "paper"); }

BENCHMARK(BM_ExampleSqp)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ExamplePaper)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_ProtocolSqp)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ProtocolPaper)->Unit(benchmark::kMillisecond)->Iterations(1);

// One cost evaluation on the example, without and with the gradient.
void costBenchmark(benchmark::State& state, bool with_gradient) {
  const auto problem = evaluation::loadProblem(kExample);
  const auto& o = problem->scene.planner;
  const planner::CostFunction cost(problem->model, problem->obstacles, o.spacing,
                                   o.barrier_distance);
  Eigen::VectorXd q(6), g;
  q << 7.0, 1.0, 3.0, 2.0, 2.0, 3.0;
  for (auto _ : state) benchmark::DoNotOptimize(cost.evaluate(q, with_gradient ? &g : nullptr));
}
void BM_Cost(benchmark::State& state) { costBenchmark(state, false); }
void BM_CostWithGradient(benchmark::State& state) { costBenchmark(state, true); }
BENCHMARK(BM_Cost);
BENCHMARK(BM_CostWithGradient);

// One cost evaluation with its gradient among n random spheres at the
// scaling scenes' density (centres in [4, 16]^2 x [3, 17.5], radii [1, 2.5]
// times (n / 6)^(-1/3)), the paper's three tubes at random configurations:
// exact, and with the sqp method's far field (PlannerOptions defaults).
void manySpheresCost(benchmark::State& state, bool far_field) {
  const int n = static_cast<int>(state.range(0));
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> xy(4.0, 16.0), z(3.0, 17.5), r(1.0, 2.5);
  std::vector<std::shared_ptr<const geometry::Obstacle>> spheres;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d c(xy(rng), xy(rng), z(rng));
    spheres.push_back(std::make_shared<geometry::Sphere>(c, std::cbrt(6.0 / n) * r(rng)));
  }
  const geometry::ObstacleSet obstacles(std::move(spheres));
  std::vector<kinematics::Tube> tubes(3);
  const double radii[] = {10.0, 5.0, 2.0};
  for (int i = 0; i < 3; ++i) tubes[i].curvature = 1.0 / radii[i];
  const Eigen::Vector3d ref(1, 0, 0);
  const kinematics::CircularArcModel model(
      tubes, kinematics::BasePose::fromDirection({10, 10, 0}, {0, 0, 1}, &ref));
  const planner::PlannerOptions o;
  const planner::FarFieldApproximation approximation{
      far_field ? o.far_field_opening : 0.0, static_cast<std::size_t>(o.far_field_min_obstacles)};
  const planner::CostFunction cost(model, obstacles, o.spacing, o.barrier_distance, approximation);
  std::vector<Eigen::VectorXd> qs;
  std::uniform_real_distribution<double> length(0.5, 8.0), angle(0.0, 6.28);
  for (int k = 0; k < 64; ++k) {
    Eigen::VectorXd q(6);
    q << length(rng), angle(rng), length(rng), angle(rng), length(rng), angle(rng);
    qs.push_back(q);
  }
  planner::CostFunction::Workspace workspace = cost.makeWorkspace();
  Eigen::VectorXd g;
  std::size_t k = 0;
  for (auto _ : state) benchmark::DoNotOptimize(cost.evaluate(qs[k++ % qs.size()], &g, workspace));
}
void BM_CostManySpheresExact(benchmark::State& state) { manySpheresCost(state, false); }
void BM_CostManySpheresFarField(benchmark::State& state) { manySpheresCost(state, true); }
BENCHMARK(BM_CostManySpheresExact)->Arg(60)->Arg(600)->Arg(6000);
BENCHMARK(BM_CostManySpheresFarField)->Arg(60)->Arg(600)->Arg(6000);

// validate() of 64 random three-tube plans beside a 200k-triangle sphere
// mesh (radius 8 about (9.5, 0, 14); most plans pass near it, some cut it), in
// full (certify 0) and certify_only (certify 1) mode, with whole arcs or
// initial pieces of spacing_tenths / 10 scene units. bounded = 0 answers every
// query exactly (the mesh behind an obstacle that only has
// signedDistance(), so the request's upper bound is ignored: validation as
// before requests carried one); 1 lets the mesh stop at the bound.
class ExactOnly final : public geometry::Obstacle {
 public:
  explicit ExactOnly(std::shared_ptr<const geometry::Obstacle> inner) : inner_(std::move(inner)) {}
  double signedDistance(const Eigen::Vector3d& p) const override {
    return inner_->signedDistance(p);
  }
  geometry::Aabb bounds() const override { return inner_->bounds(); }
  geometry::ObstacleKind kind() const override { return inner_->kind(); }

 private:
  std::shared_ptr<const geometry::Obstacle> inner_;
};

std::shared_ptr<const geometry::Obstacle> latLongSphere(int rings, double r,
                                                        const Eigen::Vector3d& c) {
  geometry::TriangleMesh m;
  const int sectors = 2 * rings;
  m.vertices.push_back(c + Eigen::Vector3d(0, 0, r));
  for (int i = 1; i < rings; ++i)
    for (int j = 0; j < sectors; ++j) {
      const double theta = M_PI * i / rings, phi = 2 * M_PI * j / sectors;
      m.vertices.push_back(c + r * Eigen::Vector3d(std::sin(theta) * std::cos(phi),
                                                   std::sin(theta) * std::sin(phi),
                                                   std::cos(theta)));
    }
  m.vertices.push_back(c - Eigen::Vector3d(0, 0, r));
  const int south = static_cast<int>(m.vertices.size()) - 1;
  auto at = [&](int i, int j) { return 1 + (i - 1) * sectors + (j % sectors); };
  for (int j = 0; j < sectors; ++j) {
    m.triangles.push_back({0, at(1, j), at(1, j + 1)});
    m.triangles.push_back({south, at(rings - 1, j + 1), at(rings - 1, j)});
    for (int i = 1; i + 1 < rings; ++i) {
      m.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  }
  return std::make_shared<geometry::MeshObstacle>(m);
}

void BM_ValidateNearMesh(benchmark::State& state) {
  const bool bounded = state.range(0) != 0, certify = state.range(1) != 0;
  const double spacing = state.range(2) > 0 ? 0.1 * static_cast<double>(state.range(2)) : INFINITY;
  static const auto mesh = latLongSphere(224, 8.0, Eigen::Vector3d(9.5, 0, 14));  // ~200k triangles
  const geometry::ObstacleSet obstacles({bounded ? mesh : std::make_shared<ExactOnly>(mesh)});
  std::vector<kinematics::Tube> tubes(3);
  const double radii[3] = {60.0, 30.0, 15.0};
  for (int i = 0; i < 3; ++i) {
    tubes[static_cast<std::size_t>(i)].curvature = 1.0 / radii[i];
    tubes[static_cast<std::size_t>(i)].max_length = 20.0;
    tubes[static_cast<std::size_t>(i)].outer_diameter = 1.2 - 0.3 * i;
  }
  const kinematics::CircularArcModel model(
      tubes, kinematics::BasePose::fromDirection({0, 0, 0}, {0, 0, 1}));
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::VectorXd> qs;
  for (int k = 0; k < 64; ++k) {
    Eigen::VectorXd q(6);
    for (int i = 0; i < 3; ++i) q[2 * i] = 12.0 * u(rng), q[2 * i + 1] = 2 * M_PI * u(rng);
    qs.push_back(q);
  }
  planner::ValidationOptions o;
  o.tolerance = 1e9;
  o.clearance = 0.5;
  o.accuracy = 1e-3;
  o.certify_only = certify;
  o.spacing = spacing;
  int valid = 0;
  for (auto _ : state) {
    valid = 0;
    for (const Eigen::VectorXd& q : qs)
      valid += planner::validate(model, obstacles, q, model.tip(q), o).valid ? 1 : 0;
  }
  state.counters["valid"] = valid;
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * qs.size()));
  state.SetLabel(std::string(bounded ? "bounded" : "exact") +
                 (certify ? " certify_only" : " full"));
}
BENCHMARK(BM_ValidateNearMesh)
    ->ArgNames({"bounded", "certify", "spacing_tenths"})
    ->Args({0, 1, 0})
    ->Args({1, 1, 0})
    ->Args({0, 0, 0})
    ->Args({1, 0, 0})
    ->Args({0, 1, 5})
    ->Args({1, 1, 5})
    ->Args({0, 0, 5})
    ->Args({1, 0, 5})
    ->Unit(benchmark::kMillisecond);

// One kinematics evaluation of the nitinol three-tube set
// (assets/example/nitinol-bending.json), 64 random configurations in turn:
// the backbone into a reused workspace, and the tip with its closed-form
// Jacobian. Issue 13's target for the bending model: <= 5 us each.
void kinematicsBenchmark(benchmark::State& state, bool jacobian) {
  const auto problem =
      evaluation::loadProblem(std::string(CANNULA_ASSETS_DIR) + "/example/nitinol-bending.json",
                              evaluation::ProblemOptions{false, "", false, 0, false, {}});
  const kinematics::KinematicModel& model = problem->model;
  std::mt19937_64 rng(3);
  std::vector<Eigen::VectorXd> qs;
  for (int k = 0; k < 64; ++k) {
    Eigen::VectorXd q(static_cast<Eigen::Index>(model.dof()));
    for (std::size_t i = 0; i < model.tubeCount(); ++i) {
      std::uniform_real_distribution<double> l(model.tube(i).min_length, model.tube(i).max_length),
          a(0.0, 6.28);
      q[kinematics::lengthIndex(i)] = l(rng);
      q[kinematics::rotationIndex(i)] = a(rng);
    }
    qs.push_back(q);
  }
  auto ws = model.makeWorkspace();
  kinematics::Backbone backbone;
  Eigen::Vector3d tip;
  kinematics::PointJacobian J;
  std::size_t k = 0;
  for (auto _ : state) {
    const Eigen::VectorXd& q = qs[k++ % qs.size()];
    if (jacobian) {
      model.tipAndJacobian(q, 1.0, *ws, tip, J);
      benchmark::DoNotOptimize(J.data());
    } else {
      model.backbone(q, *ws, backbone);
      benchmark::DoNotOptimize(backbone.tip().data());
    }
  }
}
void BM_CosseratBackbone(benchmark::State& state) {
  // The same tubes as the cosserat model: one shooting solve and its arcs.
  const auto problem =
      evaluation::loadProblem(std::string(CANNULA_ASSETS_DIR) + "/example/nitinol-bending.json",
                              evaluation::ProblemOptions{false, "", false, 0, false, {}});
  const kinematics::CosseratModel model(problem->scene.physical_tubes, problem->scene.base);
  std::mt19937_64 rng(3);
  std::vector<Eigen::VectorXd> qs;
  for (int k = 0; k < 64; ++k) {
    Eigen::VectorXd q(6);
    for (std::size_t i = 0; i < 3; ++i) {
      std::uniform_real_distribution<double> l(0.0, model.tube(i).max_length), a(0.0, 6.28);
      q[kinematics::lengthIndex(i)] = l(rng);
      q[kinematics::rotationIndex(i)] = a(rng);
    }
    qs.push_back(q);
  }
  std::size_t k = 0, solved = 0, calls = 0;
  for (auto _ : state) {
    const kinematics::Backbone b = model.backbone(qs[k++ % qs.size()]);
    solved += b.tip().allFinite() ? 1 : 0;
    ++calls;
    benchmark::DoNotOptimize(b.tip().data());
  }
  state.counters["solved_pct"] = 100.0 * double(solved) / double(std::max<std::size_t>(calls, 1));
}
BENCHMARK(BM_CosseratBackbone)->Unit(benchmark::kMicrosecond);
void BM_BendingBackbone(benchmark::State& state) { kinematicsBenchmark(state, false); }
void BM_BendingTipJacobian(benchmark::State& state) { kinematicsBenchmark(state, true); }
BENCHMARK(BM_BendingBackbone);
BENCHMARK(BM_BendingTipJacobian);

}  // namespace

BENCHMARK_MAIN();
