/// @file
/// Batch planning (`cannula batch`, CONTRACT section 5): every target of
/// every scene, results in a deterministic order whatever the thread count,
/// sharding across machines and resuming an interrupted run.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cannula/evaluation/problem.h"

namespace cannula::evaluation {

/// A loaded scene of a batch. `path` is what rows carry as `scene` (and what
/// --resume matches rows by).
struct BatchScene {
  std::string path;
  std::unique_ptr<Problem> problem;
  std::vector<Eigen::Vector3d> targets;  ///< io::batchTargets of the scene
};

/// One target to plan. `job` is its index in the whole run: scenes in the
/// order given, each scene's targets in file order.
struct BatchJob {
  std::size_t job = 0;
  std::size_t scene = 0;
  std::size_t target_index = 0;
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
};

/// A deterministic share of the jobs: shard `index` of `count` takes the
/// jobs with job % count == index (round robin, so slow scenes are spread).
/// Shards are numbered from 0.
struct Shard {
  std::size_t index = 0;
  std::size_t count = 1;
  bool contains(std::size_t job) const { return job % count == index; }
  /// Parses "I/N" with 0 <= I < N; throws InputError naming `option`.
  static Shard parse(const std::string& text, const std::string& option = "--shard");
};

/// Scene paths listed in a manifest: one a line, relative to the manifest's
/// folder (absolute paths kept); blank lines and lines starting with '#' are
/// skipped. Throws InputError (unreadable manifest, no scenes).
std::vector<std::string> readManifest(const std::string& manifest);

/// Loads each scene (errors name the scene). A scene without targets is bad input.
std::vector<BatchScene> loadBatchScenes(const std::vector<std::string>& paths,
                                        const ProblemOptions& problem = {});

/// readManifest + loadBatchScenes; errors also name the manifest line.
std::vector<BatchScene> loadManifestScenes(const std::string& manifest,
                                           const ProblemOptions& problem = {});

/// All jobs of the scenes, in order, restricted to `shard`.
std::vector<BatchJob> batchJobs(const std::vector<BatchScene>& scenes, const Shard& shard = {});

struct BatchOptions {
  /// Worker threads; 0: std::thread::hardware_concurrency(). Results do not
  /// depend on it (each target is planned independently), apart from time_s
  /// and, under a time limit, what a loaded machine manages in time.
  unsigned threads = 0;
  Shard shard;
  /// Per-target wall-clock limit in seconds replacing every scene's
  /// planner.time_limit (0: none). A target that runs out is a failed row
  /// whose reason says so.
  std::optional<double> time_limit;
  /// Replaces every scene's planner.seed.
  std::optional<std::uint64_t> seed;
  /// Replaces every scene's planner.max_restarts (0: the automatic cap).
  std::optional<int> max_restarts;
  /// Results file. Empty: rows go to standard output, in job order. Else rows
  /// are appended, each complete line with one write, to `output + ".partial"`
  /// as they finish (in job order); once every job of the shard is done the
  /// rows are written to `output` atomically, in job order, and the partial
  /// file is removed. `output` itself therefore only ever holds a finished run.
  std::string output;
  /// Keep the rows already in `output` and `output + ".partial"` (a torn last
  /// line is dropped) and plan only the remaining jobs. Rows must belong to
  /// this run (same scenes in the same order, same shard): else InputError.
  /// Also merges shards: concatenate their outputs into `output`, resume
  /// without --shard.
  bool resume = false;
};

struct BatchProgress {
  std::size_t done = 0;   ///< rows written so far in this run (excluding resumed ones)
  std::size_t total = 0;  ///< rows this run will write
  std::size_t succeeded = 0;
  std::size_t failed = 0;
  double elapsed_s = 0.0;
};

/// What a run did.
struct BatchSummary {
  std::size_t jobs = 0;            ///< jobs of all scenes (all shards)
  std::size_t in_shard = 0;        ///< jobs of this shard
  std::size_t resumed = 0;         ///< rows kept from an earlier run
  std::size_t planned = 0;         ///< targets planned now
  std::size_t succeeded = 0;       ///< of the planned ones
  std::size_t failed = 0;          ///< of the planned ones
  bool dropped_torn_line = false;  ///< a torn last line was dropped on resume
  std::size_t duplicates = 0;      ///< duplicate rows dropped on resume (first kept)
  unsigned threads = 0;
  double wall_s = 0.0;
  /// One line: "N targets planned (S success, F failed) in T s on K threads".
  std::string briefReport() const;
};

/// Called after each row is written (from one thread at a time).
using BatchProgressFn = std::function<void(const BatchProgress&)>;

/// Plans the jobs of `options.shard` and writes their rows (see
/// BatchOptions::output). Throws InputError on bad input (e.g. rows of
/// another run on --resume, an unwritable output) before planning anything
/// where it can; a write failure mid-run also throws, leaving the partial
/// file with whole lines.
BatchSummary runBatch(const std::vector<BatchScene>& scenes, const BatchOptions& options,
                      const BatchProgressFn& progress = {});

}  // namespace cannula::evaluation
