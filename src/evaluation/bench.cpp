#include "cannula/evaluation/bench.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>
#include <thread>
#include <utility>

#include "cannula/core/error.h"
#include "cannula/evaluation/problem.h"
#include "cannula/geometry/sphere_mesh.h"
#include "cannula/geometry/stl_writer.h"
#include "cannula/io/plan_io.h"
#include "cannula/io/scene.h"

namespace cannula::evaluation {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using Clock = std::chrono::steady_clock;

double seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

double ratio(double a, double b) {
  if (!std::isfinite(a) || !std::isfinite(b) || b == 0.0) return kNaN;
  return a / b;
}

// Resident memory from /proc/self/status (kB -> MiB); NaN where unavailable.
double statusMiB(const std::string& key) {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind(key + ":", 0) == 0)
      return std::strtod(line.c_str() + key.size() + 1, nullptr) / 1024.0;
  return kNaN;
}

// Resets VmHWM to the current RSS (Linux >= 4.0); false where refused.
bool resetPeakResident() {
  std::ofstream out("/proc/self/clear_refs");
  out << "5";
  out.flush();
  return out.good();
}

}  // namespace

BenchStats benchStats(const std::vector<BenchTarget>& targets) {
  BenchStats s;
  s.targets = targets.size();
  std::vector<double> times, costs;
  double sum = 0.0;
  for (const BenchTarget& t : targets) {
    times.push_back(t.time_s);
    sum += t.time_s;
    if (t.success) {
      ++s.successes;
      costs.push_back(t.cost);
    }
    if (t.limit_hit) ++s.limit_hits;
    if (t.limit_hit && !t.success) ++s.limit_failures;
  }
  s.success_rate = s.targets > 0 ? double(s.successes) / double(s.targets) : 0.0;
  s.median_s = median(times);
  s.mean_s = times.empty() ? kNaN : sum / double(times.size());
  s.min_s = times.empty() ? kNaN : *std::min_element(times.begin(), times.end());
  s.max_s = times.empty() ? kNaN : *std::max_element(times.begin(), times.end());
  s.median_cost = median(costs);
  return s;
}

BenchRatios benchRatios(const BenchStats& numerator, const BenchStats& denominator) {
  return {ratio(numerator.median_s, denominator.median_s),
          ratio(numerator.mean_s, denominator.mean_s),
          ratio(numerator.median_cost, denominator.median_cost)};
}

std::string BenchMethod::label() const {
  return std::string(planner::methodName(method)) + (exhaustive ? "-exhaustive" : "");
}

BenchQuality benchQuality(const BenchMethodRun& run, const BenchMethodRun& reference,
                          double bound) {
  BenchQuality q;
  q.bound = bound;
  std::map<std::pair<std::size_t, std::size_t>, const BenchTarget*> mine;
  for (const BenchTarget& t : run.targets) mine[{t.scene, t.target}] = &t;
  std::vector<double> ratios, run_costs, reference_costs;
  q.worst_ratio = kNaN;
  for (const BenchTarget& r : reference.targets) {
    if (!r.success) continue;
    const auto it = mine.find({r.scene, r.target});
    if (it == mine.end() || !it->second->success) {
      ++q.run_missed;
      continue;
    }
    const double x =
        r.cost > 0.0 ? it->second->cost / r.cost : (it->second->cost > 0.0 ? kNaN : 1.0);
    ++q.paired;
    run_costs.push_back(it->second->cost);
    reference_costs.push_back(r.cost);
    if (!std::isfinite(x)) continue;
    ratios.push_back(x);
    if (x > bound) ++q.above;
    if (!(x <= q.worst_ratio)) {
      q.worst_ratio = x;
      q.worst_scene = r.scene;
      q.worst_target = r.target;
    }
  }
  q.median_ratio = median(ratios);
  const double reference_median = median(reference_costs);
  q.median_cost_ratio = reference_median > 0.0 ? median(run_costs) / reference_median : kNaN;
  return q;
}

BenchStats pairedStats(const BenchMethodRun& run, const BenchMethodRun& reference) {
  std::set<std::pair<std::size_t, std::size_t>> keys;
  for (const BenchTarget& t : reference.targets) keys.insert({t.scene, t.target});
  std::vector<BenchTarget> kept;
  for (const BenchTarget& t : run.targets)
    if (keys.count({t.scene, t.target}) != 0) kept.push_back(t);
  return benchStats(kept);
}

BenchGroup runBenchGroup(const std::string& name, const std::string& kind,
                         const std::vector<BenchScene>& scenes,
                         const std::vector<BenchMethod>& methods, const BenchLog& log,
                         const ProblemOptions& problem_options) {
  BenchGroup group;
  group.name = name;
  group.kind = kind;
  // Read every scene first, so bad input is reported before any planning.
  std::vector<io::Scene> parsed;
  for (const BenchScene& s : scenes) {
    io::Scene scene = s.text.empty() ? io::loadScene(s.path) : io::parseScene(s.text, s.path);
    if (io::batchTargets(scene).empty())
      throwInputError(s.path, "targets", "a bench scene needs at least one target");
    group.scene_names.push_back(scene.name.empty() ? s.path : scene.name);
    group.scene_targets.push_back(io::batchTargets(scene).size());
    if (parsed.empty()) {
      group.obstacles = scene.obstacles.size();
      group.tubes = scene.tubes.size();
    }
    parsed.push_back(std::move(scene));
  }
  for (const BenchMethod& m : methods) {
    BenchMethodRun run;
    run.spec = m;
    for (std::size_t i = 0; i < scenes.size(); ++i) {
      // Setup: the scene read again (it is what loadProblem does) and the
      // Problem built with this method's options.
      const bool peak_reset = resetPeakResident();
      const double rss_before = statusMiB("VmRSS");
      const auto setup_started = Clock::now();
      io::Scene scene = scenes[i].text.empty() ? io::loadScene(scenes[i].path)
                                               : io::parseScene(scenes[i].text, scenes[i].path);
      scene.planner.method = m.method;
      scene.planner.threads = 1;
      if (m.exhaustive) {
        scene.planner.patience = 0;
        scene.planner.max_restarts = scene.planner.restarts;
        scene.planner.global_starts = 0;
      }
      if (m.time_limit) scene.planner.time_limit = *m.time_limit;
      const std::vector<Eigen::Vector3d> targets = io::batchTargets(scene);
      const auto problem = std::make_unique<Problem>(std::move(scene), problem_options);
      run.setup_s.push_back(seconds(setup_started));
      run.setup_peak_mib.push_back(peak_reset ? statusMiB("VmHWM") - rss_before : kNaN);
      run.fields.push_back(problem->fields);

      const std::size_t n =
          m.max_targets > 0 ? std::min(m.max_targets, targets.size()) : targets.size();
      const auto scene_started = Clock::now();
      std::size_t ok = 0;
      for (std::size_t k = 0; k < n; ++k) {
        const auto started = Clock::now();
        const planner::PlanResult plan = problem->planner.plan(targets[k]);
        BenchTarget t;
        t.time_s = seconds(started);
        t.scene = i;
        t.target = k;
        t.success = plan.success();
        t.limit_hit = plan.timed_out;
        t.cost = plan.hasAttempt() ? plan.cost : kNaN;
        t.reason = plan.reason;
        t.q = plan.q;
        ok += t.success ? 1 : 0;
        run.targets.push_back(std::move(t));
      }
      if (log) {
        char line[256];
        std::snprintf(line, sizeof line, "%s: %s, %s: setup %.3f s, %zu/%zu valid in %.3f s",
                      name.c_str(), group.scene_names[i].c_str(), m.label().c_str(),
                      run.setup_s.back(), ok, n, seconds(scene_started));
        log(line);
      }
    }
    run.stats = benchStats(run.targets);
    group.methods.push_back(std::move(run));
  }
  return group;
}

void runBenchWitness(BenchGroup& group, const std::vector<BenchScene>& scenes,
                     const WitnessOptions& options, const BenchLog& log,
                     const ProblemOptions& problem_options) {
  BenchWitness& w = group.witness;
  w = BenchWitness{};
  w.ran = true;
  w.options = options;
  const std::size_t max_targets =
      group.methods.empty() ? 0 : group.methods.front().spec.max_targets;
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const auto setup_started = Clock::now();
    io::Scene scene = scenes[i].text.empty() ? io::loadScene(scenes[i].path)
                                             : io::parseScene(scenes[i].text, scenes[i].path);
    scene.planner.method = planner::Method::kSqp;
    std::vector<Eigen::Vector3d> targets = io::batchTargets(scene);
    if (max_targets > 0 && targets.size() > max_targets) targets.resize(max_targets);
    const auto problem = std::make_unique<Problem>(std::move(scene), problem_options);
    const Witness witness(*problem, options);
    w.setup_s.push_back(seconds(setup_started));
    w.samples = witness.samples();
    const auto started = Clock::now();
    const std::vector<WitnessResult> results = witness.findAll(targets);
    w.scene_s.push_back(seconds(started));
    std::size_t reachable = 0;
    for (std::size_t k = 0; k < results.size(); ++k) {
      const WitnessResult& r = results[k];
      reachable += r.reachable() ? 1 : 0;
      w.targets.push_back({i, k, r.verdict, r.candidates, r.refined, r.time_s, r.summary});
    }
    if (log) {
      char line[256];
      std::snprintf(line, sizeof line, "%s: %s, witness: setup %.3f s, %zu/%zu reachable in %.3f s",
                    group.name.c_str(),
                    i < group.scene_names.size() ? group.scene_names[i].c_str() : "?",
                    w.setup_s.back(), reachable, results.size(), w.scene_s.back());
      log(line);
    }
  }
}

void replayCircularPlans(BenchGroup& physical, const BenchGroup& circular,
                         const std::vector<BenchScene>& physical_scenes) {
  physical.replay_miss.clear();
  if (circular.methods.empty()) return;
  std::vector<std::unique_ptr<kinematics::KinematicModel>> models;
  std::vector<std::vector<Eigen::Vector3d>> targets;
  for (const BenchScene& s : physical_scenes) {
    const io::Scene scene = s.text.empty() ? io::loadScene(s.path) : io::parseScene(s.text, s.path);
    models.push_back(io::robotModel(scene));
    targets.push_back(io::batchTargets(scene));
  }
  for (const BenchTarget& t : circular.methods.front().targets) {
    if (t.q.size() == 0 || t.scene >= models.size() || t.target >= targets[t.scene].size())
      continue;
    const kinematics::KinematicModel& model = *models[t.scene];
    if (static_cast<std::size_t>(t.q.size()) != model.dof())
      throwInputError(physical_scenes[t.scene].path, "robot.tubes",
                      "the physical scene has another number of tubes than the circular one");
    // NaN where the physical model has no backbone for q (a cosserat
    // shooting that does not converge); the summaries skip those.
    physical.replay_miss.push_back((model.tip(t.q) - targets[t.scene][t.target]).norm());
  }
}

// --- Scenes ------------------------------------------------------------------

std::vector<BenchScene> paperProtocolScenes(const evaluation::PaperProtocolOptions& options) {
  std::vector<BenchScene> out;
  for (const evaluation::PaperEnvironment& e : evaluation::paperEnvironments(options))
    out.push_back({"<paper protocol>/" + e.name + ".json", evaluation::paperSceneJson(e, options)});
  return out;
}

namespace {

const Eigen::Vector3d kStart(10.0, 10.0, 0.0);

std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}
std::string vec(const Eigen::Vector3d& v) {
  return "[" + num(v.x()) + ", " + num(v.y()) + ", " + num(v.z()) + "]";
}

}  // namespace

evaluation::PaperEnvironment scaledPaperEnvironment(std::uint64_t seed, int environment,
                                                    int spheres, int targets) {
  if (spheres < 1) throwInputError("", "spheres", "expected at least 1");
  if (targets < 1) throwInputError("", "targets", "expected at least 1");
  if (environment < 0 || environment >= 26) throwInputError("", "environment", "expected 0 to 25");
  // Environment e has its own random stream (seed, e), so drawing 0..e and
  // keeping the last is environment e alone.
  evaluation::PaperProtocolOptions options;
  options.seed = seed;
  options.environments = environment + 1;
  options.targets = targets;
  options.spheres = spheres;
  evaluation::PaperEnvironment env = evaluation::paperEnvironments(options).back();
  env.name = "spheres" + std::to_string(spheres) + "-" + static_cast<char>('a' + environment);
  return env;
}

std::string scalingSceneJson(const evaluation::PaperEnvironment& env, std::uint64_t seed,
                             const std::vector<double>& tube_radii,
                             const std::vector<std::string>& mesh_files) {
  if (!mesh_files.empty() && mesh_files.size() != env.centers.size())
    throwInputError("", "mesh_files", "expected one mesh file per sphere");
  std::string t = "{\n  \"name\": \"" + env.name + "\",\n  \"units\": \"cm\",\n";
  t += "  \"robot\": {\"tubes\": [\n";
  for (std::size_t i = 0; i < tube_radii.size(); ++i)
    t += "    {\"name\": \"tube-" + std::to_string(i + 1) +
         "\", \"radius_of_curvature\": " + num(tube_radii[i]) +
         ", \"max_length\": " + num(evaluation::kPaperMaxLength) + "}" +
         (i + 1 < tube_radii.size() ? ",\n" : "\n");
  t += "  ]},\n";
  t += "  \"start\": {\"position\": " + vec(kStart) +
       ", \"direction\": [0, 0, 1], \"reference\": [1, 0, 0]},\n";
  t += "  \"clearance\": 0,\n  \"obstacles\": [\n";
  for (std::size_t s = 0; s < env.centers.size(); ++s) {
    const std::string name = "sphere-" + std::to_string(s + 1);
    if (mesh_files.empty())
      t += "    {\"type\": \"sphere\", \"name\": \"" + name +
           "\", \"center\": " + vec(env.centers[s]) + ", \"radius\": " + num(env.radii[s]) + "}";
    else
      t += "    {\"type\": \"mesh\", \"name\": \"" + name + "\", \"file\": \"" + mesh_files[s] +
           "\"}";
    t += s + 1 < env.centers.size() ? ",\n" : "\n";
  }
  t += "  ],\n  \"targets\": [\n";
  for (std::size_t k = 0; k < env.targets.size(); ++k)
    t += "    " + vec(env.targets[k]) + (k + 1 < env.targets.size() ? ",\n" : "\n");
  t += "  ],\n";
  t += "  \"planner\": {\"method\": \"paper\", \"tolerance\": 0.3, \"spacing\": 0.5, "
       "\"restarts\": 10, \"seed\": " +
       std::to_string(seed) + "}\n}\n";
  return t;
}

std::vector<double> scalingTubeRadii(int tubes) {
  if (tubes == 3) return {10.0, 5.0, 2.0};
  if (tubes == 5) return {16.0, 10.0, 5.0, 3.5, 2.0};
  throwInputError("", "tubes", "expected 3 or 5, got " + std::to_string(tubes));
}

std::vector<BenchScene> scalingScenes(const std::string& dimension, long value,
                                      const ScalingOptions& options, const std::string& dir,
                                      long* triangles_out) {
  if (dimension != "spheres" && dimension != "triangles" && dimension != "tubes")
    throwInputError("", "dimension", "expected spheres, triangles or tubes, got " + dimension);
  if (value < 1) throwInputError("", dimension, "expected a positive count");
  if (options.environments < 1 || options.environments > 26)
    throwInputError("", "environments", "expected 1 to 26");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throwInputError(dir, "", "cannot create folder: " + ec.message());
  const int spheres = dimension == "spheres" ? static_cast<int>(value) : evaluation::kPaperSpheres;
  const std::vector<double> radii =
      scalingTubeRadii(dimension == "tubes" ? static_cast<int>(value) : 3);
  std::vector<BenchScene> out;
  for (int e = 0; e < options.environments; ++e) {
    evaluation::PaperEnvironment env =
        scaledPaperEnvironment(options.seed, e, spheres, options.targets);
    const std::string tag = dimension + std::to_string(value);
    env.name = tag + "-" + static_cast<char>('a' + e);
    std::vector<std::string> files;
    long triangles = 0;
    if (dimension == "triangles") {
      const int rings =
          geometry::sphereRingsForTriangles(value / static_cast<long>(env.centers.size()));
      for (std::size_t s = 0; s < env.centers.size(); ++s) {
        const geometry::TriangleMesh mesh =
            geometry::sphereMesh(env.centers[s], env.radii[s], rings);
        triangles += static_cast<long>(mesh.triangles.size());
        files.push_back(env.name + "-sphere-" + std::to_string(s + 1) + ".stl");
        io::writeFileAtomically((std::filesystem::path(dir) / files.back()).string(),
                                geometry::binaryStl(mesh, "cannula bench sphere mesh"));
      }
    }
    if (e == 0 && triangles_out != nullptr) *triangles_out = triangles;
    const std::string path = (std::filesystem::path(dir) / (env.name + ".json")).string();
    io::writeFileAtomically(path, scalingSceneJson(env, options.seed, radii, files));
    out.push_back({path, ""});
  }
  return out;
}

// --- Reports -----------------------------------------------------------------

namespace {

std::string fmt(double v, const char* format = "%.4g") {
  if (!std::isfinite(v)) return "-";
  char buf[48];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

std::string pad(const std::string& s, std::size_t width, bool left = false) {
  if (s.size() >= width) return s;
  return left ? s + std::string(width - s.size(), ' ') : std::string(width - s.size(), ' ') + s;
}

const BenchMethodRun* findExhaustive(const BenchGroup& g) {
  for (const BenchMethodRun& m : g.methods)
    if (m.spec.exhaustive) return &m;
  return nullptr;
}

const BenchMethodRun* findMethod(const BenchGroup& g, planner::Method method) {
  for (const BenchMethodRun& m : g.methods)
    if (m.spec.method == method && !m.spec.exhaustive) return &m;
  return nullptr;
}

double sum(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return s;
}
// Largest finite value; NaN when there is none.
double maxOf(const std::vector<double>& v) {
  double best = kNaN;
  for (double x : v)
    if (std::isfinite(x) && !(x <= best)) best = x;
  return best;
}

std::string statsRow(const std::string& label, const BenchStats& s) {
  return pad(label, 22, true) + pad(std::to_string(s.targets), 8) +
         pad(std::to_string(s.successes), 9) + pad(fmt(100.0 * s.success_rate, "%.1f"), 9) +
         pad(std::to_string(s.limit_hits), 7) + pad(fmt(1e3 * s.median_s), 12) +
         pad(fmt(1e3 * s.mean_s), 12) + pad(fmt(s.median_cost), 13) + "\n";
}

// "; 3 distance fields: 2.1 s, 96 MiB, 1 from cache" (empty without fields).
std::string fieldText(const BenchMethodRun& m) {
  std::size_t n = 0, cached = 0, bytes = 0;
  double seconds = 0.0;
  for (const auto& scene : m.fields)
    for (const geometry::DistanceFieldInfo& f : scene) {
      ++n;
      cached += f.from_cache ? 1 : 0;
      bytes += f.bytes;
      seconds += f.seconds;
    }
  if (n == 0) return "";
  return "; " + std::to_string(n) + (n == 1 ? " distance field: " : " distance fields: ") +
         fmt(seconds, "%.3f") + " s, " + fmt(double(bytes) / (1024.0 * 1024.0), "%.1f") + " MiB, " +
         std::to_string(cached) + " from cache";
}

std::string limitText(const BenchMethod& m) {
  std::string t;
  if (m.max_targets > 0) t += "first " + std::to_string(m.max_targets) + " targets per scene";
  if (m.time_limit && *m.time_limit > 0)
    t += (t.empty() ? "" : ", ") + fmt(*m.time_limit, "%g") + " s limit per target";
  return t;
}

// The witness table of every group that ran it (empty when none did).
std::string witnessText(const std::vector<BenchGroup>& groups, planner::Method default_method) {
  std::ostringstream out;
  bool header = false;
  std::vector<std::string> missed, weak;
  std::size_t width = 14;
  for (const BenchGroup& g : groups)
    for (const std::string& n : g.scene_names)
      if (g.witness.ran) width = std::max(width, g.name.size() + n.size() + 4);
  for (const BenchGroup& g : groups) {
    if (!g.witness.ran) continue;
    const BenchWitness& w = g.witness;
    if (!header) {
      header = true;
      out << "\n== witness: any valid plan, searched independently of the planner (" << w.samples
          << " sampled configurations per scene, up to " << w.options.candidates
          << " candidates and " << fmt(w.options.time_limit, "%g") << " s per target, seed "
          << w.options.seed << ") ==\n";
      out << pad("group / scene", width, true) << pad("targets", 8) << pad("reach", 7)
          << pad("unreach", 8) << pad("budget", 7)
          << pad(std::string(planner::methodName(default_method)) + "_ok", 8) << pad("missed", 7)
          << pad("setup_s", 9) << pad("search_s", 10) << "\n";
    }
    const BenchMethodRun* d = findMethod(g, default_method);
    std::map<std::pair<std::size_t, std::size_t>, const BenchTarget*> planned;
    if (d != nullptr)
      for (const BenchTarget& t : d->targets) planned[{t.scene, t.target}] = &t;
    for (std::size_t i = 0; i < g.scene_names.size(); ++i) {
      std::size_t n = 0, reach = 0, unreach = 0, budget = 0, ok = 0, miss = 0;
      for (const BenchWitnessTarget& t : w.targets) {
        if (t.scene != i) continue;
        ++n;
        const auto it = planned.find({t.scene, t.target});
        const BenchTarget* p = it == planned.end() ? nullptr : it->second;
        const std::string where =
            g.name + " / " + g.scene_names[i] + " target " + std::to_string(t.target);
        if (t.verdict == WitnessVerdict::kReachable) {
          ++reach;
          if (p != nullptr && p->success) {
            ++ok;
          } else {
            ++miss;
            missed.push_back(where + ": " + (p == nullptr ? "not planned" : p->reason));
          }
        } else {
          (t.verdict == WitnessVerdict::kBudget ? budget : unreach) += 1;
          if (p != nullptr && p->success) weak.push_back(where + ": " + t.summary);
        }
      }
      out << pad(g.name + " / " + g.scene_names[i], width, true) << pad(std::to_string(n), 8)
          << pad(std::to_string(reach), 7) << pad(std::to_string(unreach), 8)
          << pad(std::to_string(budget), 7) << pad(std::to_string(ok), 8)
          << pad(std::to_string(miss), 7)
          << pad(fmt(i < w.setup_s.size() ? w.setup_s[i] : kNaN, "%.2f"), 9)
          << pad(fmt(i < w.scene_s.size() ? w.scene_s[i] : kNaN, "%.2f"), 10) << "\n";
    }
  }
  if (!header) return "";
  out << "(reach: a plan validate() calls valid was found; unreach: unreachable as far as known; "
         "budget: the time ran out first; "
      << planner::methodName(default_method)
      << "_ok: of the reachable, those the default method solved; times: witness only, apart "
         "from the planner's)\n";
  out << "default method missed " << missed.size() << " witness-reachable target"
      << (missed.size() == 1 ? "" : "s") << (missed.empty() ? "\n" : ":\n");
  for (const std::string& m : missed) out << "  " << m << "\n";
  if (!weak.empty()) {
    out << "solved by the default method but not by the witness (the witness is too weak there):\n";
    for (const std::string& m : weak) out << "  " << m << "\n";
  }
  return out.str();
}

}  // namespace

namespace {

// The model comparison (groups of kind "models").
std::string modelsText(const std::vector<BenchGroup>& groups) {
  std::ostringstream out;
  bool header = false;
  for (const BenchGroup& g : groups) {
    if (g.kind != "models" || g.methods.empty()) continue;
    const BenchMethodRun& m = g.methods.front();
    if (!header) {
      header = true;
      out << "\n== models (" << g.name << ", method " << planner::methodName(m.spec.method)
          << ", one thread per target) ==\n";
      out << pad("model", 10, true) << pad("targets", 8) << pad("success", 8) << pad("rate_%", 8)
          << pad("median_ms", 11) << pad("mean_ms", 11) << pad("median_cost", 12)
          << pad("replay_median", 14) << pad("replay_max", 11) << pad("unsolved", 9) << "\n";
    }
    std::vector<double> miss;
    for (double v : g.replay_miss)
      if (std::isfinite(v)) miss.push_back(v);
    out << pad(g.model, 10, true) << pad(std::to_string(m.stats.targets), 8)
        << pad(std::to_string(m.stats.successes), 8)
        << pad(fmt(100.0 * m.stats.success_rate, "%.1f"), 8) << pad(fmt(1e3 * m.stats.median_s), 11)
        << pad(fmt(1e3 * m.stats.mean_s), 11) << pad(fmt(m.stats.median_cost), 12)
        << pad(miss.empty() ? "-" : fmt(median(miss)), 14) << pad(fmt(maxOf(miss)), 11)
        << pad(g.replay_miss.empty() ? "-" : std::to_string(g.replay_miss.size() - miss.size()), 9)
        << "\n";
  }
  if (header)
    out << "(replay: the circular model's plans, their lengths and rotations applied to the "
           "physical model's tubes; the distance of its tip from the target, scene units; "
           "unsolved: replays whose shooting did not converge. The physical scenes have the "
           "tubes' real diameters, the circular ones none; a cosserat success is also "
           "elastically stable)\n";
  return out.str();
}

}  // namespace

std::string benchText(const std::vector<BenchGroup>& groups, planner::Method default_method_id,
                      planner::Method reference_method_id) {
  const std::string default_method = planner::methodName(default_method_id);
  const std::string reference_method = planner::methodName(reference_method_id);
  std::ostringstream out;
  out << "cannula bench: wall time per plan() call (validation included), one thread per "
         "target, targets one after the other; setup (scene, obstacles, acceleration) "
         "timed apart\n";
  out << "default method: " << default_method << "; reference: " << reference_method << "\n";
  const std::string header = pad("method", 22, true) + pad("targets", 8) + pad("success", 9) +
                             pad("rate_%", 9) + pad("limit", 7) + pad("median_ms", 12) +
                             pad("mean_ms", 12) + pad("median_cost", 13) + "\n";
  bool scaling_header = false;
  for (const BenchGroup& g : groups) {
    if (g.kind == "scaling" || g.kind == "models") continue;
    std::size_t all = 0;
    for (std::size_t n : g.scene_targets) all += n;
    out << "\n== " << g.name << ": " << g.scene_names.size()
        << (g.scene_names.size() == 1 ? " scene, " : " scenes, ") << all << " targets ==\n";
    for (const BenchMethodRun& m : g.methods) {
      out << "setup " << m.spec.label() << ": " << fmt(sum(m.setup_s), "%.3f") << " s total, "
          << fmt(maxOf(m.setup_s), "%.3f") << " s max per scene, peak memory +"
          << fmt(maxOf(m.setup_peak_mib), "%.1f") << " MiB max";
      out << fieldText(m);
      const std::string lim = limitText(m.spec);
      if (!lim.empty()) out << " (" << lim << ")";
      out << "\n";
    }
    out << header;
    for (const BenchMethodRun& m : g.methods) out << statsRow(m.spec.label(), m.stats);
    const BenchMethodRun* d = findMethod(g, default_method_id);
    const BenchMethodRun* r = findMethod(g, reference_method_id);
    if (d != nullptr && r != nullptr && d != r) {
      BenchStats num = d->stats;
      std::string label = default_method;
      if (d->stats.targets != r->stats.targets) {
        num = pairedStats(*d, *r);
        label = default_method + " (same targets)";
        out << statsRow(label, num);
      }
      const BenchRatios q = benchRatios(num, r->stats);
      if (r->stats.limit_hits > 0)
        out << "(" << reference_method << " ran into its time limit on " << r->stats.limit_hits
            << " targets, " << r->stats.limit_failures
            << " of them without a valid plan: its times there are lower bounds, so the time "
               "ratios are upper bounds)\n";
      out << "ratio " << label << " / " << reference_method << ": median time "
          << fmt(q.median_time) << ", mean time " << fmt(q.mean_time) << ", median cost "
          << fmt(q.median_cost) << "\n";
    }
    const BenchMethodRun* x = findExhaustive(g);
    if (d != nullptr && x != nullptr) {
      const BenchQuality q = benchQuality(*d, *x);
      out << "quality " << d->spec.label() << " / " << x->spec.label()
          << " (per target, both valid on " << q.paired << "): median cost ratio "
          << fmt(q.median_ratio) << ", worst " << fmt(q.worst_ratio);
      if (std::isfinite(q.worst_ratio))
        out << " (" << g.scene_names[q.worst_scene] << " target " << q.worst_target << ")";
      out << ", " << q.above << " above " << fmt(q.bound, "%g") << "; ratio of median costs "
          << fmt(q.median_cost_ratio) << "; " << q.run_missed << " valid for " << x->spec.label()
          << " only; median time " << fmt(1e3 * d->stats.median_s) << " ms vs "
          << fmt(1e3 * x->stats.median_s) << " ms\n";
    }
  }
  for (const BenchGroup& g : groups) {
    if (g.kind != "scaling" || g.methods.empty()) continue;
    if (!scaling_header) {
      scaling_header = true;
      out << "\n== scaling (method " << planner::methodName(g.methods.front().spec.method)
          << ", one thread per target) ==\n";
      out << pad("dimension", 11, true) << pad("value", 9) << pad("scenes", 7) << pad("obst", 6)
          << pad("tubes", 6) << pad("triangles", 10) << pad("setup_s", 10) << pad("setup_MiB", 10)
          << pad("targets", 8) << pad("success", 8) << pad("limit", 6) << pad("median_ms", 11)
          << pad("mean_ms", 11) << pad("median_cost", 12) << "\n";
    }
    const BenchMethodRun& m = g.methods.front();
    out << pad(g.dimension, 11, true) << pad(std::to_string(g.value), 9)
        << pad(std::to_string(g.scene_names.size()), 7) << pad(std::to_string(g.obstacles), 6)
        << pad(std::to_string(g.tubes), 6) << pad(std::to_string(g.triangles), 10)
        << pad(fmt(maxOf(m.setup_s), "%.3f"), 10) << pad(fmt(maxOf(m.setup_peak_mib), "%.1f"), 10)
        << pad(std::to_string(m.stats.targets), 8) << pad(std::to_string(m.stats.successes), 8)
        << pad(std::to_string(m.stats.limit_hits), 6) << pad(fmt(1e3 * m.stats.median_s), 11)
        << pad(fmt(1e3 * m.stats.mean_s), 11) << pad(fmt(m.stats.median_cost), 12) << "\n";
  }
  if (scaling_header)
    out << "(setup_s, setup_MiB: the slowest scene's setup time and its largest growth of peak "
           "resident memory; triangles: of the first scene)\n";
  out << modelsText(groups);
  out << witnessText(groups, default_method_id);
  return out.str();
}

namespace {

nlohmann::ordered_json number(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}

nlohmann::ordered_json statsJson(const BenchStats& s) {
  return {{"targets", s.targets},
          {"successes", s.successes},
          {"limit_hits", s.limit_hits},
          {"limit_failures", s.limit_failures},
          {"success_rate", s.success_rate},
          {"median_ms", number(1e3 * s.median_s)},
          {"mean_ms", number(1e3 * s.mean_s)},
          {"min_ms", number(1e3 * s.min_s)},
          {"max_ms", number(1e3 * s.max_s)},
          {"median_cost", number(s.median_cost)}};
}

nlohmann::ordered_json witnessJson(const BenchGroup& g, planner::Method default_method) {
  using J = nlohmann::ordered_json;
  const BenchWitness& w = g.witness;
  const BenchMethodRun* d = findMethod(g, default_method);
  std::map<std::pair<std::size_t, std::size_t>, const BenchTarget*> planned;
  if (d != nullptr)
    for (const BenchTarget& t : d->targets) planned[{t.scene, t.target}] = &t;
  J j;
  j["samples"] = w.samples;
  j["candidates"] = w.options.candidates;
  j["time_limit_s"] = w.options.time_limit;
  j["seed"] = w.options.seed;
  J setup = J::array(), search = J::array();
  for (double s : w.setup_s) setup.push_back(s);
  for (double s : w.scene_s) search.push_back(s);
  j["setup_s"] = setup;
  j["search_s"] = search;
  std::size_t reach = 0, ok = 0;
  J targets = J::array(), missed = J::array(), weak = J::array();
  for (const BenchWitnessTarget& t : w.targets) {
    const auto it = planned.find({t.scene, t.target});
    const BenchTarget* p = it == planned.end() ? nullptr : it->second;
    const bool solved = p != nullptr && p->success;
    const bool reachable = t.verdict == WitnessVerdict::kReachable;
    reach += reachable ? 1 : 0;
    ok += reachable && solved ? 1 : 0;
    targets.push_back({{"scene", t.scene},
                       {"target", t.target},
                       {"verdict", witnessVerdictName(t.verdict)},
                       {"candidates", t.candidates},
                       {"refined", t.refined},
                       {"time_s", t.time_s},
                       {"summary", t.summary},
                       {"default_success", p == nullptr ? J(nullptr) : J(solved)}});
    if (reachable && !solved)
      missed.push_back({{"scene", t.scene},
                        {"target", t.target},
                        {"reason", p == nullptr ? std::string("not planned") : p->reason}});
    if (!reachable && solved) weak.push_back({{"scene", t.scene}, {"target", t.target}});
  }
  j["targets_searched"] = w.targets.size();
  j["reachable"] = reach;
  j["default_successes_on_reachable"] = ok;
  j["default_missed"] = missed;
  j["witness_missed"] = weak;
  j["targets"] = targets;
  return j;
}

}  // namespace

std::string benchJson(const std::vector<BenchGroup>& groups, planner::Method default_method_id,
                      planner::Method reference_method_id) {
  const std::string default_method = planner::methodName(default_method_id);
  const std::string reference_method = planner::methodName(reference_method_id);
  using J = nlohmann::ordered_json;
  J root;
  root["default_method"] = default_method;
  root["reference_method"] = reference_method;
  root["threads_per_target"] = 1;
  root["hardware_threads"] = std::thread::hardware_concurrency();
  J list = J::array();
  for (const BenchGroup& g : groups) {
    J j;
    j["name"] = g.name;
    j["kind"] = g.kind;
    if (g.kind == "scaling") {
      j["dimension"] = g.dimension;
      j["value"] = g.value;
    }
    j["obstacles"] = g.obstacles;
    j["tubes"] = g.tubes;
    j["triangles"] = g.triangles;
    J scenes = J::array();
    for (std::size_t i = 0; i < g.scene_names.size(); ++i)
      scenes.push_back({{"name", g.scene_names[i]}, {"targets", g.scene_targets[i]}});
    j["scenes"] = scenes;
    J methods = J::array();
    for (const BenchMethodRun& m : g.methods) {
      J mj;
      mj["method"] = m.spec.label();
      mj["max_targets_per_scene"] = m.spec.max_targets;
      mj["time_limit_s"] = m.spec.time_limit ? number(*m.spec.time_limit) : J(nullptr);
      J setup = J::array();
      for (double s : m.setup_s) setup.push_back(s);
      mj["setup_s"] = setup;
      J peak = J::array();
      for (double p : m.setup_peak_mib) peak.push_back(number(p));
      mj["setup_peak_mib"] = peak;
      J fields = J::array();
      for (const auto& scene : m.fields) {
        J list = J::array();
        for (const geometry::DistanceFieldInfo& f : scene)
          list.push_back({{"obstacle", f.obstacle},
                          {"nodes", {f.nodes[0], f.nodes[1], f.nodes[2]}},
                          {"cell", f.cell},
                          {"seconds", f.seconds},
                          {"bytes", f.bytes},
                          {"from_cache", f.from_cache},
                          {"method", geometry::fieldMethodName(f.method)}});
        fields.push_back(list);
      }
      mj["fields"] = fields;
      mj["stats"] = statsJson(m.stats);
      J targets = J::array();
      for (const BenchTarget& t : m.targets)
        targets.push_back({{"scene", t.scene},
                           {"target", t.target},
                           {"success", t.success},
                           {"limit_hit", t.limit_hit},
                           {"time_ms", 1e3 * t.time_s},
                           {"cost", number(t.cost)}});
      mj["targets"] = targets;
      methods.push_back(mj);
    }
    j["methods"] = methods;
    const BenchMethodRun* d = findMethod(g, default_method_id);
    const BenchMethodRun* r = findMethod(g, reference_method_id);
    if (d != nullptr && r != nullptr && d != r) {
      const BenchStats num = pairedStats(*d, *r);
      const BenchRatios q = benchRatios(num, r->stats);
      j["ratio"] = {{"numerator", default_method},       {"denominator", reference_method},
                    {"numerator_stats", statsJson(num)}, {"median_time", number(q.median_time)},
                    {"mean_time", number(q.mean_time)},  {"median_cost", number(q.median_cost)}};
    }
    const BenchMethodRun* x = findExhaustive(g);
    if (d != nullptr && x != nullptr) {
      const BenchQuality q = benchQuality(*d, *x);
      j["quality"] = {{"numerator", d->spec.label()},
                      {"reference", x->spec.label()},
                      {"paired", q.paired},
                      {"reference_only_valid", q.run_missed},
                      {"median_ratio", number(q.median_ratio)},
                      {"median_cost_ratio", number(q.median_cost_ratio)},
                      {"worst_ratio", number(q.worst_ratio)},
                      {"worst_scene", q.worst_scene},
                      {"worst_target", q.worst_target},
                      {"bound", q.bound},
                      {"above_bound", q.above}};
    }
    if (g.witness.ran) j["witness"] = witnessJson(g, default_method_id);
    if (g.kind == "models") {
      j["model"] = g.model;
      J miss = J::array();
      std::vector<double> finite;
      for (double v : g.replay_miss) {
        miss.push_back(number(v));
        if (std::isfinite(v)) finite.push_back(v);
      }
      j["replay_miss"] = miss;
      j["replay_unsolved"] = g.replay_miss.size() - finite.size();
      j["replay_miss_median"] = finite.empty() ? J(nullptr) : number(median(finite));
      j["replay_miss_max"] = finite.empty() ? J(nullptr) : number(maxOf(finite));
    }
    list.push_back(j);
  }
  root["groups"] = list;
  return root.dump(2) + "\n";
}

}  // namespace cannula::evaluation
