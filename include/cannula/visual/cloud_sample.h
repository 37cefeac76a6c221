/// @file
/// The points of a point cloud obstacle that a figure draws or an export
/// writes when the cloud has more than a budget allows: a deterministic,
/// evenly strided subsample (the same points on every run).
#pragma once

#include <cstddef>
#include <vector>

namespace cannula::visual {

/// Indices of the points kept of `count` points with at most `budget` kept:
/// all of them (0, 1, ..., count - 1) when count <= budget, else the
/// `budget` indices floor(k * count / budget), k = 0 .. budget - 1 (every
/// count / budget-th point in file order, the first one included). A budget
/// of 0 keeps nothing.
inline std::vector<std::size_t> cloudSample(std::size_t count, std::size_t budget) {
  const std::size_t n = count <= budget ? count : budget;
  std::vector<std::size_t> out(n);
  for (std::size_t k = 0; k < n; ++k)
    out[k] = count <= budget
                 ? k
                 : static_cast<std::size_t>(static_cast<unsigned long long>(k) * count / budget);
  return out;
}

}  // namespace cannula::visual
