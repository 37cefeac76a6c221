#include "cannula/kinematics/backbone.h"

#include <algorithm>
#include <cmath>

namespace cannula::kinematics {

Eigen::Vector3d Arc::point(double t) const {
  if (curvature == 0.0) return p_WS + R_WS.col(2) * t;
  const double a = curvature * t;
  // (1 - cos a) / k written as 2 sin^2(a/2) / k: no cancellation for small a.
  const double h = std::sin(0.5 * a);
  const Eigen::Vector3d local(2.0 * h * h / curvature, 0.0, std::sin(a) / curvature);
  return p_WS + R_WS * local;
}

ArcSteps::ArcSteps(const Arc& arc, double h) : arc_(arc), h_(h) {
  if (arc.curvature == 0.0) return;
  const double a = arc.curvature * h;
  const double half = std::sin(0.5 * a);
  step_sin_ = std::sin(a);
  step_vers_ = 2.0 * half * half;
}

Eigen::Vector3d ArcSteps::point() const {
  if (arc_.curvature == 0.0) return arc_.p_WS + arc_.R_WS.col(2) * t_;
  return arc_.p_WS +
         arc_.R_WS * Eigen::Vector3d(vers_ / arc_.curvature, 0.0, sin_ / arc_.curvature);
}

Eigen::Vector3d ArcSteps::tangent() const {
  if (arc_.curvature == 0.0) return arc_.R_WS.col(2);
  return arc_.R_WS * Eigen::Vector3d(sin_, 0.0, 1.0 - vers_);
}

void ArcSteps::next() {
  t_ += h_;
  if (arc_.curvature == 0.0) return;
  // angle + step: sin' = sin cos_s + cos sin_s, 1 - cos' = (1 - cos) cos_s
  // + (1 - cos_s) + sin sin_s, with cos = 1 - vers.
  const double c = 1.0 - vers_, step_cos = 1.0 - step_vers_;
  const double s = sin_ * step_cos + c * step_sin_;
  vers_ = vers_ * step_cos + step_vers_ + sin_ * step_sin_;
  sin_ = s;
}

Eigen::Matrix3d Arc::frame(double t) const {
  const double a = curvature * t;
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3d Ry;
  Ry << c, 0, s, 0, 1, 0, -s, 0, c;
  return R_WS * Ry;
}

Backbone::Backbone(std::vector<Arc> arcs, const Eigen::Matrix3d& R_W_tip,
                   const Eigen::Vector3d& p_W_tip)
    : arcs_(std::move(arcs)), R_W_tip_(R_W_tip), p_W_tip_(p_W_tip) {
  for (const Arc& arc : arcs_) total_length_ += arc.length;
}

Eigen::Vector3d Backbone::pointAt(double s) const {
  if (arcs_.empty()) return p_W_tip_;
  double remaining = std::clamp(s, 0.0, 1.0) * total_length_;
  for (const Arc& arc : arcs_) {
    if (remaining <= arc.length) return arc.point(remaining);
    remaining -= arc.length;
  }
  return p_W_tip_;
}

std::size_t Backbone::samplePieces(double length, double spacing) {
  // Counted in double and capped before the cast: an infinite length (a
  // diverged configuration, whose points are not finite anyway: one piece)
  // or a tiny spacing must not overflow it.
  constexpr double kMostPieces = 1e6;
  const double count = std::ceil(length / spacing - 1e-12);
  return static_cast<std::size_t>(
      count >= 1.0 && std::isfinite(count) ? std::min(count, kMostPieces) : 1.0);
}

void Backbone::clear() {
  arcs_.clear();
  total_length_ = 0.0;
  R_W_tip_.setIdentity();
  p_W_tip_.setZero();
  uncertainty_ = 0.0;
  stable_.reset();
}

void Backbone::appendArc(const Arc& arc) {
  arcs_.push_back(arc);
  total_length_ += arc.length;
}

void Backbone::setTip(const Eigen::Matrix3d& R_W_tip, const Eigen::Vector3d& p_W_tip) {
  R_W_tip_ = R_W_tip;
  p_W_tip_ = p_W_tip;
}

std::vector<BackbonePoint> Backbone::sample(double spacing) const {
  std::vector<BackbonePoint> points;
  sample(spacing, points);
  return points;
}

void Backbone::sample(double spacing, std::vector<BackbonePoint>& points) const {
  points.clear();
  const Eigen::Vector3d start = arcs_.empty() ? p_W_tip_ : arcs_.front().p_WS;
  points.push_back({start, 0, 0.0});
  for (std::size_t i = 0; i < arcs_.size(); ++i) {
    const Arc& arc = arcs_[i];
    if (!(arc.length > 0.0)) continue;
    const std::size_t pieces = samplePieces(arc.length, spacing);
    const double h = arc.length / static_cast<double>(pieces);
    points.back().weight += 0.5 * h;
    ArcSteps steps(arc, h);
    for (std::size_t j = 1; j <= pieces; ++j) {
      const double w = j == pieces ? 0.5 * h : h;
      steps.next();
      points.push_back({steps.point(), i, w});
    }
  }
  if (points.size() == 1) points.front().weight = 1.0;
}

}  // namespace cannula::kinematics
