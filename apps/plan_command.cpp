#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "cannula/core/disk_cache.h"
#include "cannula/core/error.h"
#include "cannula/core/math.h"
#include "cannula/evaluation/problem.h"
#include "cannula/io/plan_io.h"
#include "cannula/io/scene.h"
#include "cannula/planner/entry_space.h"
#include "cannula/visual/figure.h"
#include "commands.h"

namespace cannula::app {

namespace {

struct PlanArgs {
  std::string scene;
  std::string target;
  std::string output;
  std::string figure;
  std::string view;
  std::string json_summary;
  long long seed = -1;
  double time_limit = -1.0;
  int max_restarts = -1;
  bool quiet = false;
  bool no_field_cache = false;
};

std::string fixed(double v, int digits) {
  if (!std::isfinite(v)) return "none";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

void printSummary(const evaluation::Problem& problem, const planner::PlanResult& plan,
                  const std::string& output) {
  const io::Scene& scene = problem.scene;
  const std::string& u = scene.units;
  std::ostream& out = std::cerr;
  out << "cannula: " << scene.name << ": " << (plan.success() ? "success" : "FAILED") << " in "
      << fixed(plan.time_s, 3) << " s (" << (plan.method ? planner::methodName(*plan.method) : "no")
      << " method, " << plan.restarts << " restarts, " << plan.checked_restarts << " checked, "
      << plan.valid_restarts << " valid)\n";
  if (!plan.success()) out << "  reason: " << plan.reason << "\n";
  for (const geometry::DistanceFieldInfo& f : problem.fields)
    out << "  distance field of " << f.obstacle << ": " << f.nodes[0] << "x" << f.nodes[1] << "x"
        << f.nodes[2] << " nodes, cell " << f.cell << " " << u << ", "
        << (f.from_cache ? "read from the cache" : "built") << " in " << fixed(f.seconds, 2)
        << " s\n";
  if (plan.hasAttempt()) {
    out << "  tip error " << fixed(plan.tip_error, 4) << " " << u << " (tolerance "
        << scene.planner.tolerance << "), min clearance " << fixed(plan.min_clearance, 3) << " "
        << u;
    if (!plan.closest_obstacle.empty()) out << " (from " << plan.closest_obstacle << ")";
    out << ", cost " << plan.cost << "\n";
    if (plan.start_position && plan.start_direction)
      out << "  entry (" << fixed(plan.start_position->x(), 3) << ", "
          << fixed(plan.start_position->y(), 3) << ", " << fixed(plan.start_position->z(), 3)
          << ") " << u << ", direction (" << fixed(plan.start_direction->x(), 4) << ", "
          << fixed(plan.start_direction->y(), 4) << ", " << fixed(plan.start_direction->z(), 4)
          << ")\n";
    for (std::size_t i = 0; i < problem.model.tubeCount(); ++i)
      out << "  " << problem.model.tube(i).name << ": length "
          << fixed(kinematics::length(plan.q, i), 3) << " " << u << ", rotation "
          << fixed(kinematics::rotation(plan.q, i) * 180.0 / kPi, 1) << " deg\n";
  }
  if (!output.empty()) out << "  plan written to " << output << "\n";
}

// What a slow plan is doing, on one redrawn line of a terminal's standard
// error ("cannula: distance field 2 of 3 (skull) ..."); silent when standard
// error is not a terminal or with --quiet, so logs and pipes get only the
// summary. Cleared before anything else is printed.
class StatusLine {
 public:
  explicit StatusLine(bool on) : on_(on) {}
  ~StatusLine() { clear(); }
  void show(const std::string& text) {
    if (!on_) return;
    const std::lock_guard<std::mutex> lock(mutex_);
    std::cerr << "\rcannula: " << text << " ...\033[K" << std::flush;
    shown_ = true;
  }
  void clear() {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (shown_) std::cerr << "\r\033[K" << std::flush;
    shown_ = false;
  }
  bool on() const { return on_; }

 private:
  bool on_;
  bool shown_ = false;
  std::mutex mutex_;
};

// --json-summary: the run's numbers for scripts (the plan itself is the
// plan file's).
std::string jsonSummary(const std::string& scene_file, const evaluation::Problem& problem,
                        const planner::PlanResult& plan, double load_s, const PlanArgs& args) {
  nlohmann::json j;
  j["scene"] = scene_file;
  j["status"] = plan.success() ? "success" : "failed";
  if (!plan.success()) j["reason"] = plan.reason;
  j["load_s"] = load_s;
  j["plan_s"] = plan.time_s;
  j["restarts"] = plan.restarts;
  j["checked_restarts"] = plan.checked_restarts;
  j["valid_restarts"] = plan.valid_restarts;
  nlohmann::json fields = nlohmann::json::array();
  for (const geometry::DistanceFieldInfo& f : problem.fields)
    fields.push_back({{"obstacle", f.obstacle},
                      {"nodes", f.nodes},
                      {"cell", f.cell},
                      {"from_cache", f.from_cache},
                      {"seconds", f.seconds}});
  j["fields"] = fields;
  j["output"] = args.output.empty() ? "-" : args.output;
  if (!args.figure.empty()) j["figure"] = args.figure;
  if (!args.view.empty()) j["view"] = args.view;
  return j.dump() + "\n";
}

int runPlan(const PlanArgs& args) {
  std::unique_ptr<evaluation::Problem> problem;
  Eigen::Vector3d target;
  std::optional<Eigen::Vector3d> given;
  if (!args.target.empty()) given = parseVector3(args.target, "--target");
  if (!args.figure.empty()) checkSvgOutput(args.figure, "--figure");
  if (!args.view.empty()) checkHtmlOutput(args.view, "--view");
  // Read before planning, so a missing library is bad input, not a plan
  // without its page.
  const std::optional<visual::ThreeJs> view_js =
      args.view.empty() ? std::nullopt : std::optional<visual::ThreeJs>(viewLibrary());
  if (!args.json_summary.empty() && args.json_summary == args.output)
    throwInputError("", "--json-summary", "must not be the plan's output file");
  StatusLine status(!args.quiet && ::isatty(STDERR_FILENO) != 0);
  evaluation::ProblemOptions load = planningProblemOptions(args.no_field_cache);
  if (status.on()) load.progress = [&status](const std::string& step) { status.show(step); };
  const auto load_started = std::chrono::steady_clock::now();
  status.show("reading " + args.scene);
  io::Scene scene = io::loadScene(args.scene);
  // The target before the obstacles and tables are built (seconds on big
  // meshes or a cosserat robot's table).
  if (given) {
    target = *given;
  } else if (scene.target) {
    target = *scene.target;
  } else {
    throwInputError(
        args.scene, "target",
        scene.targets.empty()
            ? "missing (give `target` in the scene or --target X,Y,Z)"
            : "missing (the scene lists `targets`: use `cannula batch`, or --target X,Y,Z)");
  }
  problem = std::make_unique<evaluation::Problem>(std::move(scene), load);
  const double load_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - load_started).count();
  planner::PlannerOptions options = problem->planner.options();
  if (args.seed >= 0) {
    options.seed = static_cast<std::uint64_t>(args.seed);
  }
  if (args.time_limit >= 0) options.time_limit = args.time_limit;
  if (args.max_restarts >= 0) options.max_restarts = args.max_restarts;
  if (status.on())
    options.on_restart = [&status, method = std::string(planner::methodName(options.method))](
                             int restart, int planned) {
      status.show("planning (" + method + " method): restart " + std::to_string(restart + 1) +
                  " of " + std::to_string(planned));
    };
  const planner::Planner planner = problem->plannerWith(options);
  status.show("planning");
  const planner::PlanResult plan = planner.plan(target);
  status.clear();
  const std::string json = io::planToJson(plan, args.scene) + "\n";
  if (args.output.empty() || args.output == "-") {
    std::cout << json << std::flush;
  } else {
    io::writeFileAtomically(args.output, json);
  }
  // Pictures only when asked for; a free entry's plan is drawn at the pose
  // it used.
  visual::PageSummary page;
  if (!args.figure.empty() || view_js) {
    const std::unique_ptr<kinematics::KinematicModel> moved =
        planner::modelAtPlanEntry(problem->model, problem->scene.planner.entry.get(), plan);
    const std::string plan_name = args.output.empty() ? "-" : args.output;
    const visual::PlanView view = visual::makePlanView(
        problem->scene, moved ? *moved : problem->model, problem->obstacles, plan, plan_name);
    if (!args.figure.empty()) io::writeFileAtomically(args.figure, visual::renderFigure(view));
    if (view_js)
      io::writeFileAtomically(args.view,
                              visual::renderPlanPage(view, plan_name, *view_js, {}, &page));
  }
  if (!args.quiet) printSummary(*problem, plan, args.output == "-" ? "" : args.output);
  if (!args.json_summary.empty()) {
    const std::string summary = jsonSummary(args.scene, *problem, plan, load_s, args);
    if (args.json_summary == "-")
      std::cerr << summary << std::flush;
    else
      io::writeFileAtomically(args.json_summary, summary);
  }
  if (!args.quiet && !args.figure.empty())
    std::cerr << "  figure written to " << args.figure << "\n";
  if (view_js) {
    for (const std::string& note : page.notes) std::cerr << "cannula: note: " << note << "\n";
    if (!args.quiet) std::cerr << "  3D view written to " << args.view << "\n";
  }
  return plan.success() ? kExitOk : kExitNoPlan;
}

}  // namespace

evaluation::ProblemOptions planningProblemOptions(bool no_field_cache) {
  evaluation::ProblemOptions options = evaluation::environmentProblemOptions();
  if (no_field_cache) options.field_cache = false;
  return options;
}

void addNoFieldCacheFlag(CLI::App* cmd, bool& flag) {
  cmd->add_flag("--no-field-cache", flag,
                "Neither read nor write the cache of distance fields and preprocessed meshes "
                "(default: on, in $CANNULA_FIELD_CACHE, else $XDG_CACHE_HOME/cannula, else "
                "~/.cache/cannula; CANNULA_FIELD_CACHE=off turns it off too)");
}

Eigen::Vector3d parseVector3(const std::string& text, const std::string& option) {
  Eigen::Vector3d v;
  std::stringstream in(text);
  std::string part;
  int n = 0;
  while (std::getline(in, part, ',')) {
    if (n == 3) throwInputError("", option, "expected X,Y,Z, got \"" + text + "\"");
    std::size_t used = 0;
    double value = 0;
    try {
      value = std::stod(part, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    while (used < part.size() && std::isspace(static_cast<unsigned char>(part[used]))) ++used;
    if (used == 0 || used != part.size() || !std::isfinite(value))
      throwInputError("", option, "expected three finite numbers X,Y,Z, got \"" + text + "\"");
    v[n++] = value;
  }
  if (n != 3) throwInputError("", option, "expected X,Y,Z, got \"" + text + "\"");
  return v;
}

void addPlanCommand(CLI::App& app, Run& run) {
  auto args = std::make_shared<PlanArgs>();
  CLI::App* cmd = app.add_subcommand(
      "plan",
      "Plan tube lengths and rotations for the scene's target (or --target). "
      "Exit 0: valid plan; 3: no valid plan found (the plan file still holds the best attempt); "
      "2: bad input.");
  cmd->add_option("scene", args->scene, "Scene file (JSON, CONTRACT section 3)")->required();
  cmd->add_option("--target", args->target,
                  "Target X,Y,Z in scene units, replacing the scene's `target` "
                  "(write --target=X,Y,Z when X is negative)");
  cmd->add_option("-o,--output", args->output,
                  "Write the plan JSON here (atomically) instead of standard output");
  cmd->add_option(
      "--figure", args->figure,
      "Also draw the plan (or the failed attempt) as an SVG figure (see `cannula render`)");
  cmd->add_option("--seed", args->seed, "Restart seed, replacing planner.seed")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--time-limit", args->time_limit,
                  "Seconds for the target, replacing planner.time_limit (0: none); restarts go on "
                  "until a valid plan or the limit")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--max-restarts", args->max_restarts,
                  "Most restarts when the first planner.restarts find no valid plan, replacing "
                  "planner.max_restarts (0: 100, or until the time limit when one is set)")
      ->check(CLI::Range(0, 1000000));
  cmd->add_option("--view", args->view,
                  "Also write the plan (or the failed attempt) as an interactive 3D page (.html, "
                  "see `cannula view`)");
  cmd->add_option("--json-summary", args->json_summary,
                  "Also write the run's numbers for scripts as one JSON object to FILE (\"-\": "
                  "standard error): status, load and plan seconds, restarts, distance fields");
  cmd->add_flag("-q,--quiet", args->quiet,
                "No status line (a terminal's) or human summary on standard error");
  addNoFieldCacheFlag(cmd, args->no_field_cache);
  cmd->callback([args, &run] { run = [args] { return runPlan(*args); }; });
}

}  // namespace cannula::app
