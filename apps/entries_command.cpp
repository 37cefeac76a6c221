// `cannula entries`: an entry map of a scene's start.region for one target
// (issue 15 part 3; evaluation::runEntryMap).
#include <unistd.h>

#include <iostream>
#include <memory>

#include "cannula/core/error.h"
#include "cannula/evaluation/entry_map.h"
#include "commands.h"
#include "progress.h"

namespace cannula::app {

namespace {

struct EntriesArgs {
  std::string scene;
  std::string target;
  std::string output;
  long long candidates = 200;
  unsigned threads = 0;
  double time_limit = -1.0;
  int restarts = -1;
  int max_restarts = -1;
  int patience = -1;
  long long seed = -1;
  bool resume = false;
  bool quiet = false;
  bool no_field_cache = false;
};

int runEntriesCommand(const EntriesArgs& args) {
  evaluation::EntryMapOptions options;
  options.target = parseVector3(args.target, "--target");
  if (args.candidates <= 0)
    throwInputError("", "--candidates",
                    "expected at least 1 candidate, got " + std::to_string(args.candidates));
  options.candidates = static_cast<std::size_t>(args.candidates);
  options.output = args.output;
  evaluation::EntryMapFiles::of(options.output);  // a bad -o before loading anything
  options.threads = args.threads;
  options.resume = args.resume;
  if (args.time_limit >= 0) options.time_limit = args.time_limit;
  if (args.seed >= 0) options.seed = static_cast<std::uint64_t>(args.seed);
  if (args.restarts >= 0) options.restarts = args.restarts;
  if (args.max_restarts >= 0) options.max_restarts = args.max_restarts;
  if (args.patience >= 0) options.patience = args.patience;
  {
    const io::Scene scene = io::loadScene(args.scene);  // no region: fail before the obstacles
    if (scene.planner.entry == nullptr || !scene.planner.entry->region())
      throwInputError(args.scene, "start.region",
                      "missing: an entry map needs a region of candidate entries");
  }
  const std::unique_ptr<evaluation::Problem> problem =
      evaluation::loadProblem(args.scene, planningProblemOptions(args.no_field_cache));
  ProgressPrinter printer(::isatty(STDERR_FILENO) != 0, "cannula entries", "candidates");
  evaluation::BatchProgressFn progress;
  if (!args.quiet) progress = [&printer](const evaluation::BatchProgress& p) { printer(p); };
  const evaluation::EntryMapSummary s = evaluation::runEntryMap(*problem, options, progress);
  if (!args.quiet) {
    if (s.dropped_torn_line)
      std::cerr << "cannula entries: dropped a torn last line of the earlier run\n";
    std::cerr << "cannula entries: " << s.briefReport() << "; wrote " << s.files.jsonl << ", "
              << s.files.svg << ", " << s.files.ply << "\n";
  }
  return kExitOk;
}

}  // namespace

void addEntriesCommand(CLI::App& app, Run& run) {
  auto args = std::make_shared<EntriesArgs>();
  CLI::App* cmd = app.add_subcommand(
      "entries",
      "Entry map: plan --target from N candidate entry points spread over the scene's "
      "start.region (each entry point held at its candidate, the direction free in "
      "start.direction_cone, or fixed when it is 0) and write MAP.jsonl (one row per candidate, "
      "in candidate order whatever the thread count), MAP.svg (the candidates on the region's "
      "chart coloured by cost, failures as grey crosses, the best ringed) and MAP.ply (the "
      "region's surface with per-vertex colours). Exit 0 when the run went through, 2 on bad "
      "input.");
  cmd->add_option("scene", args->scene, "Scene file (JSON) with a start.region")->required();
  cmd->add_option("--target", args->target, "Target X,Y,Z (scene units)")->required();
  cmd->add_option("--candidates", args->candidates, "Number of candidate entries (default 200)");
  cmd->add_option("-o,--output", args->output,
                  "MAP stem or MAP.jsonl: writes MAP.jsonl, MAP.svg and MAP.ply (rows go to "
                  "MAP.jsonl.partial as they finish; the three files appear at the end)")
      ->required();
  cmd->add_option("--threads", args->threads, "Worker threads (default: all cores)")
      ->check(CLI::Range(1u, 4096u));
  cmd->add_option("--time-limit", args->time_limit,
                  "Seconds per candidate, replacing planner.time_limit (0: none)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--seed", args->seed,
                  "Seed of the candidates and the planner, replacing planner.seed")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--restarts", args->restarts,
                  "Restarts per candidate, replacing planner.restarts")
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--max-restarts", args->max_restarts,
                  "Most restarts per candidate when the first --restarts find no valid plan "
                  "(default: --restarts, no escalation; 0: 100)")
      ->check(CLI::Range(0, 1000000));
  cmd->add_option("--patience", args->patience,
                  "A candidate stops once this many restarts in a row did not improve its best "
                  "valid plan, replacing planner.patience (default 3; 0: every restart)")
      ->check(CLI::Range(0, 1000000));
  cmd->add_flag("--resume", args->resume,
                "Keep the rows of MAP.jsonl and MAP.jsonl.partial and plan only the missing "
                "candidates (rows of another scene, target, --candidates or --seed are refused)");
  cmd->add_flag("-q,--quiet", args->quiet, "No progress or summary on standard error");
  addNoFieldCacheFlag(cmd, args->no_field_cache);
  cmd->callback([args, &run] { run = [args] { return runEntriesCommand(*args); }; });
}

}  // namespace cannula::app
