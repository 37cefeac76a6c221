// Subcommands of the `cannula` executable. Each adds itself to the CLI11 app
// and sets `run` to what executes it once the command line is parsed.
#pragma once

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <functional>
#include <string>

#include "cannula/evaluation/problem.h"
#include "cannula/visual/plan_page.h"

namespace cannula::app {

using Run = std::function<int()>;

void addPlanCommand(CLI::App& app, Run& run);
void addExportCommand(CLI::App& app, Run& run);
void addRenderCommand(CLI::App& app, Run& run);
void addViewCommand(CLI::App& app, Run& run);
void addBatchCommand(CLI::App& app, Run& run);
void addEntriesCommand(CLI::App& app, Run& run);
void addGenerateCommand(CLI::App& app, Run& run);
void addReportCommand(CLI::App& app, Run& run);
void addBenchCommand(CLI::App& app, Run& run);

/// Throws InputError naming `option` unless `path` ends in .svg (visual_commands.cpp).
void checkSvgOutput(const std::string& path, const std::string& option);
/// Throws InputError naming `option` unless `path` ends in .html or .htm.
void checkHtmlOutput(const std::string& path, const std::string& option);
/// The three.js `cannula view` inlines: $CANNULA_THREE_JS (a folder), else
/// libjs-three's. Throws InputError when it cannot be read.
visual::ThreeJs viewLibrary();

/// Parses "X,Y,Z" (three finite numbers); throws InputError naming `option`.
Eigen::Vector3d parseVector3(const std::string& text, const std::string& option);

/// How the command line builds Problems for planning: distance fields on,
/// and, unless `no_field_cache` (--no-field-cache) or CANNULA_FIELD_CACHE=off,
/// their cache (with the preprocessed meshes) in CANNULA_FIELD_CACHE, else
/// $XDG_CACHE_HOME/cannula, else ~/.cache/cannula, when the scene names no
/// folder; bounded by CANNULA_CACHE_SIZE (default 2 GiB). Throws
/// InputError for a bad CANNULA_CACHE_SIZE. Export and render build theirs
/// with distance_fields off (and so no cache).
evaluation::ProblemOptions planningProblemOptions(bool no_field_cache = false);

/// Adds --no-field-cache to `cmd`, setting `flag` (plan_command.cpp).
void addNoFieldCacheFlag(CLI::App* cmd, bool& flag);

/// Exit codes (CONTRACT section 5).
constexpr int kExitOk = 0;
constexpr int kExitBadInput = 2;
constexpr int kExitNoPlan = 3;

}  // namespace cannula::app
