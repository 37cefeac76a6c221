/// @file
/// Length units of scene files. Internally every length is in the scene's units.
#pragma once

#include <optional>
#include <string>

namespace cannula {

/// Length of one unit named `name` ("mm", "cm" or "m") in centimetres, or
/// nothing for an unknown name. The paper's defaults are given in cm and are
/// converted with this factor.
std::optional<double> unitInCentimetres(const std::string& name);

}  // namespace cannula
