/// @file
/// Result rows of `cannula batch` (JSON Lines, CONTRACT section 4): writing
/// one row and reading result files back (for --resume, merging and reports).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "cannula/planner/plan_result.h"

namespace cannula::io {

/// One row of a results file, with the keys cannula reads back. Lengths and
/// costs are in the scene's units; absent or null numbers are NaN.
struct ResultRow {
  std::string line;  ///< the row as read, without its newline
  std::string scene;
  long long job = -1;           ///< "job": global job index of its batch (-1 if absent)
  long long target_index = -1;  ///< "target_index": index among the scene's targets (-1 if absent)
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  bool success = false;
  std::string reason;
  /// "model": the robot model that planned it; "circular" when absent (rows
  /// written before plans named their model were all circular).
  std::string model = "circular";
  double time_s = std::numeric_limits<double>::quiet_NaN();
  double cost = std::numeric_limits<double>::quiet_NaN();
  double min_clearance = std::numeric_limits<double>::quiet_NaN();
  double tip_error = std::numeric_limits<double>::quiet_NaN();
  /// "planner" without its "overrides": the settings the row was planned
  /// with, as canonical JSON text (plannerFlagsJson's with_overrides false);
  /// empty when the row has none (rows written before batch recorded them).
  std::string planner_flags;
};

/// The planner settings a batch row records under "planner", so that
/// --resume can refuse to mix rows planned with different flags: the
/// effective method, seed, time limit (s, 0: none) and max_restarts (0: the
/// automatic cap) of the row's scene after the command line's overrides, and
/// which of them the command line overrode ("seed", "time_limit",
/// "max_restarts", in that order).
struct PlannerFlags {
  std::string method;
  std::uint64_t seed = 0;
  double time_limit = 0.0;
  int max_restarts = 0;
  std::vector<std::string> overrides;
};

/// `{"max_restarts":0,"method":"sqp","overrides":[],"seed":1,"time_limit":0.0}`:
/// canonical text (the same flags give the same text). Without
/// `with_overrides`, the settings alone: what parseResultRow's planner_flags
/// of a row holding the full text is, and what --resume compares (a flag
/// that sets a scene's own value changes no setting).
std::string plannerFlagsJson(const PlannerFlags& flags, bool with_overrides = true);

/// io::planToJson's line (no newline) extended by "target_index" and "job",
/// the keys that identify a row for --resume and merging, and by
/// "planner": `flags_json` (plannerFlagsJson's text) unless it is empty.
std::string batchRowJson(const planner::PlanResult& plan, const std::string& scene,
                         std::size_t target_index, std::size_t job,
                         const std::string& flags_json = {});

/// Parses one row; `where` names it in messages ("results.jsonl:12").
/// Requires `scene`, `target` and `status`. Throws InputError.
ResultRow parseResultRow(const std::string& line, const std::string& where);

struct ResultsFile {
  std::vector<ResultRow> rows;  ///< complete rows, in file order
  /// The file ended in a line without its newline (a row torn by an
  /// interrupted write); it is not in `rows`.
  bool torn_tail = false;
};

/// Reads a results file. Blank lines are skipped. A last line without a
/// newline is dropped (torn_tail) when `drop_torn_tail`, otherwise parsed like
/// any other. Throws InputError naming the file and line.
ResultsFile readResults(const std::string& path, bool drop_torn_tail);

}  // namespace cannula::io
