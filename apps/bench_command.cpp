// `cannula bench`: the default method against the paper's on the paper
// protocol (and anatomy scenes), and the scaling table. The work is in
// src/evaluation/bench.cpp; this file parses options and prints.
#include <filesystem>
#include <iostream>
#include <random>

#include "cannula/core/error.h"
#include "cannula/evaluation/bench.h"
#include "cannula/io/plan_io.h"
#include "cannula/planner/options.h"
#include "commands.h"

namespace cannula::app {

namespace {

struct BenchArgs {
  evaluation::PaperProtocolOptions protocol{1, 5, 20};
  std::string method = planner::methodName(planner::PlannerOptions{}.method);
  std::size_t paper_targets = 0;
  bool no_protocol = false;
  std::vector<std::string> anatomy;
  std::size_t anatomy_targets = 0;
  std::size_t anatomy_paper_targets = 2;
  double paper_time_limit = 60.0;
  double time_limit = -1.0;
  bool scaling = false;
  bool no_exhaustive = false;
  evaluation::ScalingOptions scaling_options;
  std::string scaling_dir;
  std::string json;
  bool quiet = false;
  bool witness = false;
  evaluation::WitnessOptions witness_options;
  bool no_field_cache = false;
  bool models = false;
  std::size_t models_cosserat_targets = 4;
  double models_cosserat_time_limit = 10.0;
};

// A fresh folder under the system temp dir, removed when the object dies
// (unless it was given).
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& given) : keep_(!given.empty()) {
    if (keep_) {
      path_ = given;
    } else {
      std::random_device rd;
      path_ = (std::filesystem::temp_directory_path() /
               ("cannula-bench-" + std::to_string(rd()) + std::to_string(rd())))
                  .string();
    }
  }
  ~ScratchDir() {
    std::error_code ec;
    if (!keep_) std::filesystem::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const std::string& path() const { return path_; }

 private:
  bool keep_;
  std::string path_;
};

int runBenchCommand(const BenchArgs& args) {
  if (args.no_protocol && args.anatomy.empty() && !args.scaling && !args.models)
    throwInputError("", "--no-protocol",
                    "nothing to run (add --anatomy SCENE, --models or --scaling)");
  if (!args.json.empty()) {
    const std::filesystem::path parent = std::filesystem::path(args.json).parent_path();
    if (!parent.empty() && !std::filesystem::is_directory(parent))
      throwInputError(args.json, "--json", "folder does not exist");
  }
  for (const std::string& a : args.anatomy)
    if (!std::filesystem::is_regular_file(a)) throwInputError(a, "--anatomy", "no such scene file");

  evaluation::BenchLog log;
  if (!args.quiet)
    log = [](const std::string& line) { std::cerr << "cannula bench: " << line << "\n"; };

  const std::optional<planner::Method> parsed = planner::parseMethod(args.method);
  if (!parsed) throwInputError("", "--method", planner::unknownMethodMessage(args.method));
  const planner::Method method = *parsed;
  evaluation::BenchMethod def{method, 0, std::nullopt};
  if (args.time_limit >= 0)
    def.time_limit = args.time_limit;
  else if (method == planner::Method::kPaper)
    def.time_limit = args.paper_time_limit;
  evaluation::BenchMethod paper{planner::Method::kPaper, 0, args.paper_time_limit};
  auto methods = [&](std::size_t def_targets, std::size_t paper_targets) {
    std::vector<evaluation::BenchMethod> m;
    evaluation::BenchMethod d = def;
    d.max_targets = def_targets;
    m.push_back(d);
    if (method == planner::Method::kSqp && !args.no_exhaustive) {
      // The quality reference: the same targets, every restart, no global stage.
      evaluation::BenchMethod x = d;
      x.exhaustive = true;
      m.push_back(x);
    }
    if (method != planner::Method::kPaper) {
      evaluation::BenchMethod p = paper;
      p.max_targets = paper_targets;
      m.push_back(p);
    }
    return m;
  };

  std::vector<evaluation::BenchGroup> groups;
  if (!args.no_protocol) {
    const auto scenes = evaluation::paperProtocolScenes(args.protocol);
    evaluation::BenchGroup g = evaluation::runBenchGroup(
        "paper protocol, seed " + std::to_string(args.protocol.seed), "protocol", scenes,
        methods(0, args.paper_targets), log, planningProblemOptions(args.no_field_cache));
    if (args.witness)
      evaluation::runBenchWitness(g, scenes, args.witness_options, log,
                                  planningProblemOptions(args.no_field_cache));
    groups.push_back(std::move(g));
  }
  for (const std::string& a : args.anatomy) {
    evaluation::BenchGroup g = evaluation::runBenchGroup(
        "anatomy " + std::filesystem::path(a).stem().string(), "anatomy", {{a, ""}},
        methods(args.anatomy_targets, args.anatomy_paper_targets), log,
        planningProblemOptions(args.no_field_cache));
    if (args.witness)
      evaluation::runBenchWitness(g, {{a, ""}}, args.witness_options, log,
                                  planningProblemOptions(args.no_field_cache));
    groups.push_back(std::move(g));
  }
  if (args.models) {
    // The paper protocol's spheres and targets with each robot model, the
    // default method only; then the circular plans replayed through the
    // physical models.
    std::size_t circular = groups.size();
    for (const char* model : {"circular", "bending", "cosserat"}) {
      evaluation::PaperProtocolOptions o = args.protocol;
      o.model = model;
      const auto scenes = evaluation::paperProtocolScenes(o);
      // Each cosserat evaluation is a shooting solve: plan only the first
      // --models-cosserat-targets targets per environment, under a limit
      // (the replay covers every target).
      evaluation::BenchMethod m = def;
      if (o.model == "cosserat") {
        m.max_targets = args.models_cosserat_targets;
        m.time_limit = args.models_cosserat_time_limit;
      }
      evaluation::BenchGroup g =
          evaluation::runBenchGroup("paper protocol, seed " + std::to_string(o.seed), "models",
                                    scenes, {m}, log, planningProblemOptions(args.no_field_cache));
      g.model = model;
      if (g.model == "circular")
        circular = groups.size();
      else
        evaluation::replayCircularPlans(g, groups[circular], scenes);
      groups.push_back(std::move(g));
    }
  }
  if (args.scaling) {
    ScratchDir dir(args.scaling_dir);
    // The rows measure building the fields: never read from (or fill) the cache.
    evaluation::ProblemOptions scaling_options = planningProblemOptions(true);
    const std::vector<std::pair<std::string, long>> rows = {
        {"spheres", 6},        {"spheres", 60},        {"spheres", 600}, {"triangles", 20000},
        {"triangles", 200000}, {"triangles", 1000000}, {"tubes", 3},     {"tubes", 5}};
    for (const auto& [dimension, value] : rows) {
      long triangles = 0;
      const auto scenes =
          evaluation::scalingScenes(dimension, value, args.scaling_options, dir.path(), &triangles);
      evaluation::BenchGroup g = evaluation::runBenchGroup(
          dimension + " " + std::to_string(value), "scaling", scenes, {def}, log, scaling_options);
      g.dimension = dimension;
      g.value = value;
      g.triangles = triangles;
      groups.push_back(std::move(g));
      // The big meshes are only needed while their row runs.
      if (args.scaling_dir.empty() && dimension == "triangles")
        for (const auto& s : scenes) {
          std::error_code ec;
          std::filesystem::remove(s.path, ec);
        }
    }
  }

  std::cout << evaluation::benchText(groups, method) << std::flush;
  if (!args.json.empty()) io::writeFileAtomically(args.json, evaluation::benchJson(groups, method));
  return kExitOk;
}

}  // namespace

void addBenchCommand(CLI::App& app, Run& run) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* cmd = app.add_subcommand(
      "bench",
      "Time the default planner method against the paper's: the paper protocol (generated in "
      "memory), optional anatomy scenes, optional scaling table. One thread per target, "
      "targets one after the other; tables on standard output, progress on standard error");
  cmd->add_option("--seed", args->protocol.seed, "Seed of the generated scenes (default 1)");
  cmd->add_option("--environments", args->protocol.environments,
                  "Paper-protocol environments (default 5, at most 26)")
      ->check(CLI::Range(1, 26));
  cmd->add_option("--targets", args->protocol.targets,
                  "Targets per paper-protocol environment (default 20)")
      ->check(CLI::Range(1, 1000000));
  cmd->add_option(
         "--method", args->method,
         std::string("The method compared with \"paper\" (default: planner.method's default, ") +
             planner::methodName(planner::PlannerOptions{}.method) + ")")
      ->check(CLI::IsMember({"paper", "sqp"}));
  cmd->add_option("--paper-targets", args->paper_targets,
                  "The paper method plans only the first N targets of each protocol environment "
                  "(default: all)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1000000}));
  cmd->add_flag("--models", args->models,
                "Add the robot models' comparison: the paper protocol's spheres and targets "
                "with the circular model and with the bending model's nitinol set "
                "(docs/models.md), the default method; success, time, cost, and how far each "
                "circular plan's tube values miss the target on the physical model");
  cmd->add_option("--models-cosserat-targets", args->models_cosserat_targets,
                  "With --models, the cosserat model plans the first N targets of each "
                  "environment (default 4; each evaluation is a shooting solve)");
  cmd->add_option("--models-cosserat-time-limit", args->models_cosserat_time_limit,
                  "With --models, seconds per target for the cosserat model (default 10)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--no-protocol", args->no_protocol,
                "Skip the paper protocol (with --anatomy or --scaling)");
  cmd->add_option("--anatomy", args->anatomy,
                  "Also bench this scene file's targets (repeatable), e.g. "
                  "assets/anatomy/skull-ct.json")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--anatomy-targets", args->anatomy_targets,
                  "The default method plans only the first N targets of each anatomy scene "
                  "(default: all)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1000000}));
  cmd->add_option("--anatomy-paper-targets", args->anatomy_paper_targets,
                  "The paper method plans the first N targets of each anatomy scene (default 2; "
                  "minutes each on big meshes)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1000000}));
  cmd->add_option("--paper-time-limit", args->paper_time_limit,
                  "Seconds per target for the paper method (default 60; 0: none); a target "
                  "that runs out without a valid plan is a failure, and every run it cuts short is "
                  "counted under 'limit'")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--time-limit", args->time_limit,
                  "Seconds per target for the default method (default: the scene's "
                  "planner.time_limit)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--scaling", args->scaling,
                "Also the scaling table (default method): 6/60/600 spheres, 20k/200k/1M "
                "triangles, 3/5 tubes");
  cmd->add_flag("--no-exhaustive", args->no_exhaustive,
                "Skip the quality reference (sqp-exhaustive: every restart, no early stop, no "
                "global stage) on the protocol and anatomy scenes");
  cmd->add_option("--scaling-environments", args->scaling_options.environments,
                  "Environments per scaling row (default 2)")
      ->check(CLI::Range(1, 26));
  cmd->add_option("--scaling-targets", args->scaling_options.targets,
                  "Targets per scaling environment (default 10)")
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--scaling-dir", args->scaling_dir,
                  "Write (and keep) the scaling scenes and meshes here (default: a temporary "
                  "folder, removed)");
  cmd->add_flag("--witness", args->witness,
                "Also search every target the default method plans (protocol and anatomy) for "
                "any valid plan, independently of the planner, and print the witness table");
  cmd->add_option("--witness-time-limit", args->witness_options.time_limit,
                  "Seconds per target for the witness search (default 120; 0: none)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--witness-samples", args->witness_options.samples,
                  "Configurations the witness samples per scene (default 2^20 up to 3 tubes, 4x "
                  "per extra tube)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 28));
  cmd->add_option("--witness-candidates", args->witness_options.candidates,
                  "Nearest sampled configurations the witness refines per target at most "
                  "(default 2000)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{100000000}));
  cmd->add_option("--witness-threads", args->witness_options.threads,
                  "Threads of the witness search (default: every hardware thread)")
      ->check(CLI::Range(1, 1024));
  cmd->add_option("--json", args->json, "Also write every number as JSON to FILE (atomically)");
  cmd->add_flag("-q,--quiet", args->quiet, "No progress lines on standard error");
  addNoFieldCacheFlag(cmd, args->no_field_cache);
  cmd->callback([args, &run] {
    args->scaling_options.seed = args->protocol.seed;
    args->witness_options.seed = args->protocol.seed;
    run = [args] { return runBenchCommand(*args); };
  });
}

}  // namespace cannula::app
