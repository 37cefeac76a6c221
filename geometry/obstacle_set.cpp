#include "cannula/geometry/obstacle_set.h"

#include <algorithm>
#include <limits>

namespace cannula::geometry {

void ObstacleSet::signedDistances(const Eigen::Vector3d& p_W, double* out) const {
  for (std::size_t j = 0; j < obstacles_.size(); ++j) out[j] = obstacles_[j]->signedDistance(p_W);
}

double ObstacleSet::minSignedDistance(const Eigen::Vector3d& p_W) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& obstacle : obstacles_) best = std::min(best, obstacle->signedDistance(p_W));
  return best;
}

}  // namespace cannula::geometry
