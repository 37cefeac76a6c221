#include <unistd.h>

#include <iostream>
#include <thread>

#include "cannula/core/error.h"
#include "cannula/evaluation/batch.h"
#include "commands.h"
#include "progress.h"

namespace cannula::app {

namespace {

struct BatchArgs {
  std::vector<std::string> scenes;
  std::string manifest;
  std::string output;
  unsigned threads = 0;
  std::string shard;
  double time_limit = -1.0;
  int max_restarts = -1;
  long long seed = -1;
  bool resume = false;
  bool quiet = false;
  bool no_field_cache = false;
};

int runBatchCommand(const BatchArgs& args) {
  if (args.scenes.empty() == args.manifest.empty())
    throwInputError("", "", "give scene files or --manifest FILE (not both)");
  evaluation::BatchOptions options;
  if (!args.shard.empty()) options.shard = evaluation::Shard::parse(args.shard);
  options.threads = args.threads;
  if (args.time_limit >= 0) options.time_limit = args.time_limit;
  if (args.seed >= 0) options.seed = static_cast<std::uint64_t>(args.seed);
  if (args.max_restarts >= 0) options.max_restarts = args.max_restarts;
  options.output = args.output == "-" ? "" : args.output;
  options.resume = args.resume;

  const std::vector<evaluation::BatchScene> scenes =
      args.manifest.empty()
          ? evaluation::loadBatchScenes(args.scenes, planningProblemOptions(args.no_field_cache))
          : evaluation::loadManifestScenes(args.manifest,
                                           planningProblemOptions(args.no_field_cache));
  ProgressPrinter printer(::isatty(STDERR_FILENO) != 0);
  evaluation::BatchProgressFn progress;
  if (!args.quiet) progress = [&printer](const evaluation::BatchProgress& p) { printer(p); };
  const evaluation::BatchSummary s = evaluation::runBatch(scenes, options, progress);
  if (!args.quiet) {
    if (s.dropped_torn_line)
      std::cerr << "cannula batch: dropped a torn last line of the earlier run\n";
    if (s.duplicates > 0)
      std::cerr << "cannula batch: dropped " << s.duplicates << " duplicate rows (first kept)\n";
    std::cerr << "cannula batch: " << s.briefReport();
    if (options.shard.count > 1)
      std::cerr << "; shard " << options.shard.index << "/" << options.shard.count << " holds "
                << s.in_shard << " of " << s.jobs << " targets";
    if (!options.output.empty()) std::cerr << "; results in " << options.output;
    std::cerr << "\n";
  }
  return kExitOk;
}

}  // namespace

void addBatchCommand(CLI::App& app, Run& run) {
  auto args = std::make_shared<BatchArgs>();
  CLI::App* cmd = app.add_subcommand(
      "batch",
      "Plan every target of every scene; one JSON line per target, in the same order whatever "
      "the thread count. Exit 0 when the run went through (whatever each target's status), "
      "2 on bad input.");
  cmd->add_option("scenes", args->scenes, "Scene files (JSON)");
  cmd->add_option("--manifest", args->manifest,
                  "File listing scene paths, one a line, relative to the manifest");
  cmd->add_option("-o,--output", args->output,
                  "Results file (JSON Lines). Rows go to OUT.partial as they finish; OUT appears "
                  "complete, in job order, when the run ends. Default: standard output");
  cmd->add_option("--threads", args->threads, "Worker threads (default: all cores)")
      ->check(CLI::Range(1u, 4096u));
  cmd->add_option("--shard", args->shard,
                  "I/N: plan only jobs with index % N == I (0 <= I < N), for job arrays");
  cmd->add_option("--time-limit", args->time_limit,
                  "Seconds per target, replacing planner.time_limit (0: none); a target that "
                  "runs out is a failed row")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--seed", args->seed, "Restart seed, replacing planner.seed")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option(
         "--max-restarts", args->max_restarts,
         "Most restarts per target when the first planner.restarts find no valid plan, "
         "replacing planner.max_restarts (0: 100, or until the time limit when one is set)")
      ->check(CLI::Range(0, 1000000));
  cmd->add_flag("--resume", args->resume,
                "Keep rows already in OUT and OUT.partial and plan only the missing targets "
                "(also merges concatenated shard outputs)");
  cmd->add_flag("-q,--quiet", args->quiet, "No progress or summary on standard error");
  addNoFieldCacheFlag(cmd, args->no_field_cache);
  cmd->callback([args, &run] { run = [args] { return runBatchCommand(*args); }; });
}

}  // namespace cannula::app
