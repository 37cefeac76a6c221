#include "cannula/geometry/complement_obstacle.h"

#include <stdexcept>

namespace cannula::geometry {

namespace {

DistanceResult negated(DistanceResult r) {
  r.distance = -r.distance;
  r.gradient_W = -r.gradient_W;
  return r;
}

}  // namespace

ComplementObstacle::ComplementObstacle(std::shared_ptr<const Obstacle> inner)
    : inner_(std::move(inner)) {
  if (inner_ == nullptr) throw std::invalid_argument("ComplementObstacle: no inner obstacle");
  setName(inner_->name());
}

double ComplementObstacle::signedDistance(const Eigen::Vector3d& p_W) const {
  return -inner_->signedDistance(p_W);
}

DistanceResult ComplementObstacle::distance(const Eigen::Vector3d& p_W) const {
  return negated(inner_->distance(p_W));
}

DistanceResult ComplementObstacle::distance(const Eigen::Vector3d& p_W,
                                            const DistanceRequest& request) const {
  DistanceRequest exact = request;
  exact.upper_bound = std::numeric_limits<double>::infinity();
  return negated(inner_->distance(p_W, exact));
}

}  // namespace cannula::geometry
