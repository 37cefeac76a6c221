/// @file
/// Sample statistics shared by `cannula report` and `cannula bench`: one
/// median, one set of order statistics.
#pragma once

#include <cstddef>
#include <limits>
#include <vector>

namespace cannula::evaluation {

/// Median of `v` (NaNs are ignored; the mean of the middle two for an even
/// count); NaN when nothing is left.
double median(std::vector<double> v);

/// Summary of a sample. NaN where undefined (empty sample; sd of one value).
struct SampleStats {
  std::size_t n = 0;
  double median = std::numeric_limits<double>::quiet_NaN();
  double mean = std::numeric_limits<double>::quiet_NaN();
  double sd = std::numeric_limits<double>::quiet_NaN();  ///< sample standard deviation (n - 1)
  double min = std::numeric_limits<double>::quiet_NaN();
  double max = std::numeric_limits<double>::quiet_NaN();
  double q1 = std::numeric_limits<double>::quiet_NaN();  ///< quartiles, linear interpolation
  double q3 = std::numeric_limits<double>::quiet_NaN();
};

/// Statistics of `values` (NaNs are ignored). The median of an even count is
/// the mean of the middle two; quartiles interpolate linearly between order
/// statistics (R's type 7).
SampleStats sampleStats(std::vector<double> values);

}  // namespace cannula::evaluation
