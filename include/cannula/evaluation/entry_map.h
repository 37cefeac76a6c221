/// @file
/// Entry maps (`cannula entries`, issue 15 part 3): plan one target from many
/// candidate entry points spread over a scene's start.region, each with the
/// entry point held at the candidate, and show which entries work and at
/// what cost (JSON Lines, an SVG map, a coloured PLY surface).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "cannula/evaluation/batch.h"
#include "cannula/evaluation/problem.h"
#include "cannula/planner/entry_space.h"

namespace cannula::evaluation {

/// The three files of a map. `-o MAP` names a stem or the .jsonl path:
/// "out/m" and "out/m.jsonl" both give out/m.jsonl, out/m.svg, out/m.ply.
struct EntryMapFiles {
  std::string jsonl, svg, ply;
  /// Throws InputError naming `option` for an empty stem or one ending in '/'
  /// or with another extension among .svg, .ply, .json.
  static EntryMapFiles of(const std::string& output, const std::string& option = "-o");
};

/// One candidate's outcome: a row of MAP.jsonl.
struct EntryMapRow {
  std::size_t candidate = 0;                             ///< index in candidate order
  Eigen::Vector3d position = Eigen::Vector3d::Zero();    ///< the entry point (the candidate)
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  ///< the insertion direction used
  bool success = false;
  double cost = 0.0;           ///< NaN when no attempt was made
  double min_clearance = 0.0;  ///< NaN when unknown; +inf without obstacles
  double tip_error = 0.0;
  double time_s = 0.0;
  std::string reason;  ///< why it failed; empty on success
  /// The plan's configuration (or the best attempt's; empty when none), so
  /// a row can be re-checked: planner::validate on the model based at
  /// (position, direction).
  std::vector<double> q;
};

/// What identifies a run: --resume keeps only rows of the same run.
struct EntryMapRun {
  std::string scene;  ///< the scene path as given
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  std::size_t candidates = 0;
  std::uint64_t seed = 0;  ///< the candidates' and the planner's seed
};

/// The first `n` poses of `space` (EntrySpace::pose(seed, i), i = 0..n-1):
/// candidate 0 the nominal entry, the others spread over the region as the
/// planner's restarts are (Halton strata for a ball or disc, farthest-point
/// order for points and mesh patches; a point list shorter than n repeats).
std::vector<Eigen::Vector3d> entryCandidates(const planner::EntrySpace& space, std::uint64_t seed,
                                             std::size_t n);

/// The entry space of one candidate: the entry point held at `position` (a
/// region of that one point), the direction free in `space`'s cone (fixed
/// when the cone is 0), `space`'s reference.
planner::EntrySpace candidateSpace(const planner::EntrySpace& space,
                                   const Eigen::Vector3d& position);

struct EntryMapOptions {
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  std::size_t candidates = 200;
  unsigned threads = 0;  ///< 0: all cores
  std::string output;    ///< stem or .jsonl path (EntryMapFiles::of)
  bool resume = false;
  std::optional<double> time_limit;   ///< replaces planner.time_limit
  std::optional<std::uint64_t> seed;  ///< replaces planner.seed
  /// Replaces planner.max_restarts; default: planner.restarts (no escalation,
  /// every candidate the same budget).
  std::optional<int> max_restarts;
  std::optional<int> restarts;  ///< replaces planner.restarts
  /// Replaces planner.patience; default kPatience: a map compares many
  /// candidates, so each stops once that many restarts in a row did not
  /// improve its best valid plan (0: every restart, as a single plan runs).
  std::optional<int> patience;
  static constexpr int kPatience = 3;
};

struct EntryMapSummary {
  EntryMapFiles files;
  std::vector<EntryMapRow> rows;  ///< all rows, candidate order
  std::size_t resumed = 0, planned = 0, succeeded = 0, failed = 0;
  std::optional<std::size_t> best;  ///< index into rows of the lowest-cost success
  unsigned threads = 0;
  double wall_s = 0.0;
  bool dropped_torn_line = false;
  std::string briefReport() const;
};

/// Plans every candidate and writes the three files. Rows go to
/// MAP.jsonl.partial as they finish (whole lines, in candidate order);
/// MAP.jsonl, .svg and .ply are written atomically at the end and the
/// partial file removed. Throws InputError for a scene without
/// start.region, candidates == 0, a bad output or rows of another run.
EntryMapSummary runEntryMap(const Problem& problem, const EntryMapOptions& options,
                            const BatchProgressFn& progress = {});

/// The row as one JSON line (no newline), with the run's identity.
std::string entryMapRowJson(const EntryMapRow& row, const EntryMapRun& run);

/// The SVG map: candidates on the region's chart coloured by cost.
std::string entryMapSvg(const planner::EntrySpace& space, const EntryMapRun& run,
                        const std::vector<EntryMapRow>& rows, const std::string& units);

/// The region's surface as ASCII PLY with per-vertex colours from the rows.
std::string entryMapPly(const planner::EntrySpace& space, const std::vector<EntryMapRow>& rows);

}  // namespace cannula::evaluation
