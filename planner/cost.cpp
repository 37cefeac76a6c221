#include "cannula/planner/cost.h"

#include <algorithm>
#include <Eigen/Geometry>
#include <cmath>

#include "cannula/kinematics/jacobian.h"

namespace cannula::planner {

double barrierPotential(double d, double eps) {
  if (d >= eps) return 1.0 / (d * d);
  const double inv = 1.0 / eps;
  return inv * inv + 2.0 * (eps - d) * inv * inv * inv;
}

double barrierDerivative(double d, double eps) {
  const double x = d >= eps ? d : eps;
  return -2.0 / (x * x * x);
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

namespace {

// Sum over obstacles of barrierPotential(d(p)) and its gradient in p.
struct PointPotential {
  double value = 0.0;
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
};

PointPotential pointPotential(const geometry::ObstacleSet& obstacles, const Eigen::Vector3d& p,
                              double eps, double fd_step) {
  PointPotential out;
  for (std::size_t j = 0; j < obstacles.size(); ++j) {
    const geometry::Obstacle& obstacle = obstacles[j];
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
  return out;
}

}  // namespace

double CostFunction::evaluate(const kinematics::Configuration& q,
                              Eigen::VectorXd* gradient) const {
  if (gradient == nullptr) return cost(q);
  const auto n = static_cast<Eigen::Index>(model_.dof());
  gradient->setZero(n);
  if (obstacles_.empty()) return 0.0;

  const auto* arc_model = dynamic_cast<const kinematics::CircularArcModel*>(&model_);
  if (arc_model == nullptr) {
    // No closed-form Jacobian for this model: central differences of c(q).
    Eigen::VectorXd x = q;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double h = i % 2 == 0 ? 1e-4 * spacing_ : 1e-6;
      x[i] = q[i] + h;
      const double hi = cost(x);
      x[i] = q[i] - h;
      const double lo = cost(x);
      x[i] = q[i];
      (*gradient)[i] = (hi - lo) / (2.0 * h);
    }
    return cost(q);
  }

  const kinematics::Backbone backbone = model_.backbone(q);
  const kinematics::BackboneJacobian jacobian(backbone);
  const double fd_step = 1e-3 * spacing_;
  const auto& arcs = backbone.arcs();
  // S = sum_k w_k P(p_k), W = sum_k w_k = total length, c = S / W. Arc i's
  // samples j = 0..n_i sit at fraction j / n_i and weigh h_i / 2, h_i, ...,
  // h_i, h_i / 2 with h_i = l_i / n_i; an arc's first sample is the previous
  // arc's last (the same point, the weights add up as in Backbone::sample).
  // The point motion enters through one force/moment sum per arc
  // (BackboneJacobian::addWrench) plus each sample's motion along its arc.
  double S = 0.0, W = 0.0;
  PointPotential shared = pointPotential(obstacles_, arcs.empty() ? backbone.tip() : arcs.front().p_WS,
                                         barrier_distance_, fd_step);
  for (std::size_t i = 0; i < arcs.size(); ++i) {
    const kinematics::Arc& arc = arcs[i];
    const double l = arc.length > 0.0 ? arc.length : 0.0;
    const std::size_t pieces = kinematics::Backbone::samplePieces(l, spacing_);
    const double inv_n = 1.0 / static_cast<double>(pieces);
    const double h = l * inv_n;
    const auto li = static_cast<Eigen::Index>(2 * i);
    Eigen::Vector3d force = Eigen::Vector3d::Zero(), moment = Eigen::Vector3d::Zero();
    double own = 0.0;  // d S / d l_i from the samples sliding along arc i
    for (std::size_t j = 0; j <= pieces; ++j) {
      const double share = (j == 0 || j == pieces) ? 0.5 : 1.0;  // weight = share * h
      const double t = h * static_cast<double>(j);
      Eigen::Vector3d p, tangent;
      if (arc.curvature == 0.0) {
        p = arc.p_WS + arc.R_WS.col(2) * t;
        tangent = arc.R_WS.col(2);
      } else {
        const double angle = arc.curvature * t;
        const double sa = std::sin(angle), ca = std::cos(angle), half = std::sin(0.5 * angle);
        p = arc.p_WS + arc.R_WS * Eigen::Vector3d(2.0 * half * half / arc.curvature, 0.0, sa / arc.curvature);
        tangent = arc.R_WS * Eigen::Vector3d(sa, 0.0, ca);
      }
      const PointPotential here =
          j == 0 ? shared : pointPotential(obstacles_, p, barrier_distance_, fd_step);
      const double w = share * h;
      S += w * here.value;
      W += w;
      (*gradient)[li] += share * inv_n * here.value;  // d weight / d l_i
      const Eigen::Vector3d g = w * here.gradient;
      force += g;
      moment += p.cross(g);
      own += static_cast<double>(j) * inv_n * g.dot(tangent);
      if (j == pieces) shared = here;
    }
    jacobian.addWrench(i, force, moment, *gradient);
    (*gradient)[li] += own;
  }
  if (!(W > 0.0)) {
    gradient->setZero(n);
    return shared.value;
  }
  const double c = S / W;
  // gradient holds d S / d q; d W / d l_i = 1 for every arc.
  for (std::size_t i = 0; i < arcs.size(); ++i) (*gradient)[static_cast<Eigen::Index>(2 * i)] -= c;
  *gradient /= W;
  return c;
}

}  // namespace cannula::planner
