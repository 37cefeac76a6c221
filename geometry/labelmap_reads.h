// Private to the geometry layer: how many label volumes readLabelVolume has
// read in this process (the tests' evidence that a scene listing many labels
// of one file reads it once).
#pragma once

#include <cstddef>

namespace cannula::geometry::detail {

std::size_t labelVolumeReads();

}  // namespace cannula::geometry::detail
