#include "cannula/planner/cost.h"

namespace cannula::planner {

double barrierPotential(double d, double eps) {
  if (d >= eps) return 1.0 / (d * d);
  const double inv = 1.0 / eps;
  return inv * inv + 2.0 * (eps - d) * inv * inv * inv;
}

CostFunction::CostFunction(const kinematics::KinematicModel& model,
                           const geometry::ObstacleSet& obstacles, double spacing,
                           double barrier_distance)
    : model_(model), obstacles_(obstacles), spacing_(spacing), barrier_distance_(barrier_distance) {}

double CostFunction::cost(const kinematics::Backbone& backbone) const {
  if (obstacles_.empty()) return 0.0;
  const auto points = backbone.sample(spacing_);
  double total_weight = 0.0;
  double sum = 0.0;
  for (const auto& point : points) {
    total_weight += point.weight;
    double at_point = 0.0;
    for (std::size_t j = 0; j < obstacles_.size(); ++j)
      at_point += barrierPotential(obstacles_[j].signedDistance(point.p_W), barrier_distance_);
    sum += point.weight * at_point;
  }
  return sum / total_weight;
}

}  // namespace cannula::planner
