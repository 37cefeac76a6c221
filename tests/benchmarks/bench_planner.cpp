// Planner speed (Google Benchmark): the "sqp" method against the paper's on
// the bundled example and on the paper's protocol (generated 6-sphere 20 cm
// environments). Each protocol run plans every target once and reports the
// median time per target, the success rate and the median plan cost as
// counters. Run by hand: build-X/tests/bench_planner [--benchmark_filter=...].
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "cannula/evaluation/paper_protocol.h"
#include "cannula/io/scene.h"
#include "cannula/planner/cost.h"
#include "cannula/evaluation/problem.h"

namespace {

using namespace cannula;

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Plans every target once per iteration; counters per target.
void planAll(benchmark::State& state, const std::vector<std::unique_ptr<evaluation::Problem>>& problems,
             const std::string& method) {
  std::vector<double> times, costs;
  int success = 0, total = 0;
  for (auto _ : state) {
    times.clear();
    costs.clear();
    success = total = 0;
    for (const auto& problem : problems) {
      planner::PlannerOptions options = problem->scene.planner;
      options.method = method;
      const planner::Planner p(problem->model, problem->obstacles, problem->scene.clearance, options);
      for (const Eigen::Vector3d& target : io::batchTargets(problem->scene)) {
        const auto started = std::chrono::steady_clock::now();
        const planner::PlanResult plan = p.plan(target);
        times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count());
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
  state.counters["median_ms"] = 1e3 * median(times);
  state.counters["success_pct"] = total > 0 ? 100.0 * success / total : 0.0;
  state.counters["median_cost"] = median(costs);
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
  const planner::CostFunction cost(problem->model, problem->obstacles, o.spacing, o.barrier_distance);
  Eigen::VectorXd q(6), g;
  q << 7.0, 1.0, 3.0, 2.0, 2.0, 3.0;
  for (auto _ : state) benchmark::DoNotOptimize(cost.evaluate(q, with_gradient ? &g : nullptr));
}
void BM_Cost(benchmark::State& state) { costBenchmark(state, false); }
void BM_CostWithGradient(benchmark::State& state) { costBenchmark(state, true); }
BENCHMARK(BM_Cost);
BENCHMARK(BM_CostWithGradient);

}  // namespace

BENCHMARK_MAIN();
