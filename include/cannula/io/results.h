/// @file
/// Result rows of `cannula batch` (JSON Lines, CONTRACT section 4): writing
/// one row and reading result files back (for --resume, merging and reports).
#pragma once

#include <Eigen/Core>
#include <cstddef>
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
};

/// io::planToJson's line (no newline) extended by "target_index" and "job",
/// the keys that identify a row for --resume and merging.
std::string batchRowJson(const planner::PlanResult& plan, const std::string& scene,
                         std::size_t target_index, std::size_t job);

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
