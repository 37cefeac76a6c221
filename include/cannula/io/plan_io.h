/// @file
/// Plan output (CONTRACT section 4).
#pragma once

#include <string>

#include "cannula/core/files.h"
#include "cannula/planner/plan_result.h"

namespace cannula::io {

/// The plan as one line of JSON, keys in the contract's order. `scene` is the
/// scene path as the user gave it. Non-finite numbers (min_clearance without
/// obstacles) are written as null.
std::string planToJson(const planner::PlanResult& plan, const std::string& scene);

/// Reads a plan written by planToJson (tubes, tip, target, status, ...).
/// Throws cannula::InputError naming the file and key.
planner::PlanResult loadPlan(const std::string& path);

// Kept in io's namespace for its callers (defined in core/files.h).
using cannula::readFile;
using cannula::writeFileAtomically;

}  // namespace cannula::io
