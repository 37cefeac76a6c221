/// @file
/// Mathematical constants shared by every layer (one definition of pi).
#pragma once

namespace cannula {

/// pi, to double precision.
inline constexpr double kPi = 3.14159265358979323846;
/// 2 pi: a full turn in radians.
inline constexpr double kTwoPi = 2.0 * kPi;

}  // namespace cannula
