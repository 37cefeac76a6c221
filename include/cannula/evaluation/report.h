/// @file
/// `cannula report`: the seed paper's Table I per scene (median, mean and
/// standard deviation of planning time; success rate) plus cost and clearance
/// statistics, as text, Markdown and CSV, and an SVG figure of the per-scene
/// time distributions. Pure functions over result rows; no I/O but the reader.
#pragma once

#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "cannula/evaluation/statistics.h"
#include "cannula/io/results.h"

namespace cannula::evaluation {

/// One scene's (or all scenes') figures.
struct SceneReport {
  std::string scene;  ///< the rows' `scene`
  std::string label;  ///< short name: the file's stem (the path if stems collide)
  /// The rows' robot model (ResultRow::model); "mixed" when they differ,
  /// empty for "all" when the report holds several.
  std::string model;
  std::size_t targets = 0;
  std::size_t succeeded = 0;
  SampleStats time;           ///< time_s of every row, success or not (the paper: time per trial)
  SampleStats cost;           ///< of successful rows
  SampleStats clearance;      ///< min_clearance of successful rows (scene units)
  std::vector<double> times;  ///< per row, file order
  std::vector<bool> success;  ///< per row
  double successRate() const { return targets ? double(succeeded) / double(targets) : 0.0; }
};

struct Report {
  std::vector<SceneReport> scenes;  ///< in order of first appearance
  /// With rows of several robot models: every row of one model together
  /// (label "all <model>"), in order of first appearance; else empty. The
  /// models side by side: success, time, cost, clearance.
  std::vector<SceneReport> models;
  SceneReport all;  ///< every row together (label "all")
};

/// Groups rows by `scene`. Throws InputError when two rows are the same
/// target of the same scene (`target_index`, else the coordinates), i.e. a
/// file was merged twice. `where` names the rows' origin in messages.
Report buildReport(const std::vector<io::ResultRow>& rows, const std::string& where = "");

/// A fixed-width table for a terminal.
std::string reportText(const Report& report);
/// The same table in Markdown (GitHub flavoured).
std::string reportMarkdown(const Report& report);
/// One line per scene plus "all": full-precision numbers, empty where undefined.
std::string reportCsv(const Report& report);
/// A self-contained SVG (no scripts, fonts or external references): per-scene
/// planning times on a log axis, box (quartiles, median) and whiskers
/// (min-max) over jittered points, failed targets as red crosses.
std::string reportSvg(const Report& report);

}  // namespace cannula::evaluation
