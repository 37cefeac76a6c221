/// @file
/// Plan output (CONTRACT section 4) and safe file writing.
#pragma once

#include <string>

#include "cannula/planner/plan_result.h"

namespace cannula::io {

/// The plan as one line of JSON, keys in the contract's order. `scene` is the
/// scene path as the user gave it. Non-finite numbers (min_clearance without
/// obstacles) are written as null.
std::string planToJson(const planner::PlanResult& plan, const std::string& scene);

/// Reads a plan written by planToJson (tubes, tip, target, status, ...).
/// Throws cannula::InputError naming the file and key.
planner::PlanResult loadPlan(const std::string& path);

/// Writes `content` to `path` through a temporary file in the same folder and
/// a rename, so `path` is either untouched or complete. Throws InputError.
void writeFileAtomically(const std::string& path, const std::string& content);

/// Reads a whole file; throws InputError naming it when it cannot be read.
std::string readFile(const std::string& path);

}  // namespace cannula::io
