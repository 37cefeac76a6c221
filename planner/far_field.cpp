#include "far_field.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

#include "cannula/planner/cost.h"

namespace cannula::planner::detail {

void addExactPotential(const geometry::Obstacle& obstacle, const Eigen::Vector3d& p, double eps,
                       double fd_step, PointPotential& out) {
  const geometry::DistanceResult r = obstacle.distance(p);
  out.value += barrierPotential(r.distance, eps);
  Eigen::Vector3d grad = r.gradient_W;
  if (grad.squaredNorm() == 0.0) {
    // No gradient from the obstacle: central differences of the distance.
    for (int a = 0; a < 3; ++a) {
      Eigen::Vector3d hi = p, lo = p;
      hi[a] += fd_step;
      lo[a] -= fd_step;
      grad[a] = (obstacle.signedDistance(hi) - obstacle.signedDistance(lo)) / (2.0 * fd_step);
    }
  }
  out.gradient += barrierDerivative(r.distance, eps) * grad;
}

namespace {

constexpr std::uint32_t kLeafSize = 4;

// Fitted far-field radius of an obstacle: d(p) ~ |p - c| - rho far from its
// box's centre c, from six probes ten diagonals away along the axes (exact
// for a sphere); kept in [0, diagonal / 2], and diagonal / 4 when a probe
// answers no finite number. (A box with NaN bounds has a NaN diagonal: its
// nodes are never far, so its obstacle is always queried exactly.)
double fittedRadius(const geometry::Obstacle& obstacle, const Eigen::Vector3d& c, double diagonal) {
  if (!(diagonal > 0.0) || !std::isfinite(diagonal)) return 0.0;
  const double reach = 10.0 * diagonal;
  double sum = 0.0;
  for (int a = 0; a < 3; ++a)
    for (double sign : {-1.0, 1.0}) {
      Eigen::Vector3d probe = c;
      probe[a] += sign * reach;
      sum += reach - obstacle.signedDistance(probe);
    }
  const double rho = sum / 6.0;
  if (!std::isfinite(rho)) return 0.25 * diagonal;
  return std::clamp(rho, 0.0, 0.5 * diagonal);
}

}  // namespace

FarField::FarField(const geometry::ObstacleSet& obstacles, double opening)
    : obstacles_(obstacles), opening_(opening) {
  const std::size_t n = obstacles.size();
  std::vector<geometry::Aabb> boxes(n);
  std::vector<Eigen::Vector3d> centres(n);
  std::vector<double> radii(n);
  for (std::size_t j = 0; j < n; ++j) {
    boxes[j] = obstacles[j].bounds();
    centres[j] = 0.5 * (boxes[j].min + boxes[j].max);
    radii[j] = fittedRadius(obstacles[j], centres[j], (boxes[j].max - boxes[j].min).norm());
  }
  order_.resize(n);
  std::iota(order_.begin(), order_.end(), 0u);
  nodes_.reserve(2 * n / kLeafSize + 2);
  if (n > 0) build(0, static_cast<std::uint32_t>(n), centres, radii, boxes);
}

std::uint32_t FarField::build(std::uint32_t first, std::uint32_t size,
                              const std::vector<Eigen::Vector3d>& centres,
                              const std::vector<double>& radii,
                              const std::vector<geometry::Aabb>& boxes) {
  const auto index = static_cast<std::uint32_t>(nodes_.size());
  nodes_.emplace_back();
  Node node;
  node.lo = boxes[order_[first]].min;
  node.hi = boxes[order_[first]].max;
  node.centre.setZero();
  Eigen::Vector3d centre_lo = centres[order_[first]], centre_hi = centre_lo;
  for (std::uint32_t k = first; k < first + size; ++k) {
    const std::uint32_t j = order_[k];
    node.lo = node.lo.cwiseMin(boxes[j].min);
    node.hi = node.hi.cwiseMax(boxes[j].max);
    node.centre += centres[j];
    node.radius += radii[j];
    centre_lo = centre_lo.cwiseMin(centres[j]);
    centre_hi = centre_hi.cwiseMax(centres[j]);
  }
  node.count = static_cast<double>(size);
  node.centre /= node.count;
  node.radius /= node.count;
  node.diagonal = (node.hi - node.lo).norm();
  node.first = first;
  node.size = size;
  if (size > kLeafSize) {
    // Median split of the centres along their widest axis.
    int axis = 0;
    (centre_hi - centre_lo).maxCoeff(&axis);
    const std::uint32_t half = size / 2;
    std::nth_element(order_.begin() + first, order_.begin() + first + half,
                     order_.begin() + first + size, [&](std::uint32_t a, std::uint32_t b) {
                       return centres[a][axis] < centres[b][axis];
                     });
    node.left = build(first, half, centres, radii, boxes);
    node.right = build(first + half, size - half, centres, radii, boxes);
  }
  nodes_[index] = node;
  return index;
}

bool FarField::farDistance(const Node& n, const Eigen::Vector3d& p, double eps, double& s,
                           Eigen::Vector3d* ds) const {
  const Eigen::Vector3d below = n.lo - p, above = p - n.hi;
  const Eigen::Vector3d out = below.cwiseMax(above).cwiseMax(0.0);
  const double dmin2 = out.squaredNorm();
  // diagonal <= opening * dmin, and dmin > eps.
  if (!(n.diagonal * n.diagonal <= opening_ * opening_ * dmin2) || !(dmin2 > eps * eps))
    return false;
  const Eigen::Vector3d to_centre = p - n.centre;
  const double r = to_centre.norm();
  s = r - n.radius;
  const double dmin = std::sqrt(dmin2);
  if (s < dmin) {
    // Clamped to dist(p, B): d/dp of it is (p - nearest box point) / dmin.
    s = dmin;
    if (ds != nullptr) *ds = (p - p.cwiseMax(n.lo).cwiseMin(n.hi)) / dmin;
    return true;
  }
  // The farthest corner: per axis the bound farther from p.
  Eigen::Vector3d far_corner;
  for (int a = 0; a < 3; ++a) far_corner[a] = -below[a] > above[a] ? n.lo[a] : n.hi[a];
  const Eigen::Vector3d to_far = p - far_corner;
  const double dmax = to_far.norm();
  if (s > dmax) {
    s = dmax;
    if (ds != nullptr) *ds = to_far / dmax;
    return true;
  }
  if (ds != nullptr) *ds = to_centre / r;  // r >= s + R >= dmin > 0
  return true;
}

double FarField::potential(const Eigen::Vector3d& p, double eps) const {
  double value = 0.0;
  if (nodes_.empty()) return value;
  std::array<std::uint32_t, 128> stack;
  std::size_t top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    double s;
    if (farDistance(n, p, eps, s, nullptr)) {
      value += n.count * barrierPotential(s, eps);
    } else if (n.left == 0) {
      for (std::uint32_t k = n.first; k < n.first + n.size; ++k)
        value += barrierPotential(obstacles_[order_[k]].signedDistance(p), eps);
    } else {
      stack[top++] = n.right;
      stack[top++] = n.left;
    }
  }
  return value;
}

PointPotential FarField::potentialAndGradient(const Eigen::Vector3d& p, double eps,
                                              double fd_step) const {
  PointPotential out;
  if (nodes_.empty()) return out;
  std::array<std::uint32_t, 128> stack;
  std::size_t top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    double s;
    Eigen::Vector3d ds;
    if (farDistance(n, p, eps, s, &ds)) {
      out.value += n.count * barrierPotential(s, eps);
      out.gradient += (n.count * barrierDerivative(s, eps)) * ds;
    } else if (n.left == 0) {
      for (std::uint32_t k = n.first; k < n.first + n.size; ++k)
        addExactPotential(obstacles_[order_[k]], p, eps, fd_step, out);
    } else {
      stack[top++] = n.right;
      stack[top++] = n.left;
    }
  }
  return out;
}

}  // namespace cannula::planner::detail
