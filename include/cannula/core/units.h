/// @file
/// Length units of scene files. Internally every length is in the scene's units.
#pragma once

#include <optional>
#include <string>

namespace cannula {

/// Largest magnitude of any coordinate or length a scene or an obstacle file
/// may hold, in scene units (1000 km in mm): beyond it squares, sums and unit
/// conversions inside the planner would lose every digit or overflow.
inline constexpr double kMaxSceneMagnitude = 1e9;

/// Length of one unit named `name` ("mm", "cm" or "m") in centimetres, or
/// nothing for an unknown name. The paper's defaults are given in cm and are
/// converted with this factor.
std::optional<double> unitInCentimetres(const std::string& name);

}  // namespace cannula
