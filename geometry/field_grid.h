// Private to the geometry layer: the node lattice of a DistanceField and
// the thread count its builds use.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstddef>
#include <thread>

namespace cannula::geometry::detail {

/// Nodes origin + cell (i, j, k), 0 <= i < n[0] and so on, x fastest.
struct Grid {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double cell = 1.0;
  std::array<int, 3> n{};

  std::size_t count() const {
    return static_cast<std::size_t>(n[0]) * static_cast<std::size_t>(n[1]) *
           static_cast<std::size_t>(n[2]);
  }
  std::size_t index(int i, int j, int k) const {
    return (static_cast<std::size_t>(k) * static_cast<std::size_t>(n[1]) +
            static_cast<std::size_t>(j)) *
               static_cast<std::size_t>(n[0]) +
           static_cast<std::size_t>(i);
  }
  Eigen::Vector3d point(int i, int j, int k) const {
    return origin + cell * Eigen::Vector3d(i, j, k);
  }
  Eigen::Vector3d point(std::size_t idx) const {
    const auto nx = static_cast<std::size_t>(n[0]), ny = static_cast<std::size_t>(n[1]);
    return point(static_cast<int>(idx % nx), static_cast<int>((idx / nx) % ny),
                 static_cast<int>(idx / (nx * ny)));
  }
};

/// `requested` threads, or for 0 the machine's (at most 8).
inline unsigned workerCount(unsigned requested = 0) {
  if (requested > 0) return requested;
  return std::max(1u, std::min(8u, std::thread::hardware_concurrency()));
}

}  // namespace cannula::geometry::detail
