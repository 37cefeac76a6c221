// Subcommands of the `cannula` executable. Each adds itself to the CLI11 app
// and sets `run` to what executes it once the command line is parsed.
#pragma once

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <functional>
#include <string>

#include "cannula/evaluation/problem.h"

namespace cannula::app {

using Run = std::function<int()>;

void addPlanCommand(CLI::App& app, Run& run);
void addExportCommand(CLI::App& app, Run& run);
void addRenderCommand(CLI::App& app, Run& run);
void addBatchCommand(CLI::App& app, Run& run);
void addGenerateCommand(CLI::App& app, Run& run);
void addReportCommand(CLI::App& app, Run& run);
void addBenchCommand(CLI::App& app, Run& run);

/// Throws InputError naming `option` unless `path` ends in .svg (visual_commands.cpp).
void checkSvgOutput(const std::string& path, const std::string& option);

/// Parses "X,Y,Z" (three finite numbers); throws InputError naming `option`.
Eigen::Vector3d parseVector3(const std::string& text, const std::string& option);

/// How the command line builds Problems for planning: distance fields on,
/// their cache from CANNULA_FIELD_CACHE when the scene names none (main.cpp).
/// Export and render build theirs with distance_fields off.
evaluation::ProblemOptions planningProblemOptions();

/// Exit codes (CONTRACT section 5).
constexpr int kExitOk = 0;
constexpr int kExitBadInput = 2;
constexpr int kExitNoPlan = 3;

}  // namespace cannula::app
