#include "cannula/kinematics/bending_model.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <stdexcept>
#include <string>

#include "curvature_arcs.h"

namespace cannula::kinematics {

using detail::rotZ;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

[[noreturn]] void badTube(std::size_t i, const std::string& what) {
  throw std::invalid_argument("tube " + std::to_string(i + 1) + ": " + what);
}

// The integrals over t in [0, T] of an arc of curvature k that the
// derivatives need, in the arc's start frame (bending toward x, rotating
// about y): f1 = sin(kT)/k, f2 = (1 - cos kT)/k, f3 = (1 - cos kT)/k^2,
// f4 = (T - sin(kT)/k)/k. Written to keep every digit as k -> 0 (f1 -> T,
// f2 -> 0, f3 -> T^2/2, f4 -> 0).
struct ArcIntegrals {
  double f1, f2, f3, f4;
};

ArcIntegrals arcIntegrals(double k, double T) {
  const double x = k * T;
  const double half = 0.5 * x;
  // sin(x/2) / (x/2), by its series where the quotient would lose digits.
  const double sinc_half = std::abs(half) < 1e-4 ? 1.0 - half * half / 6.0 : std::sin(half) / half;
  const double sinc = std::abs(x) < 1e-4 ? 1.0 - x * x / 6.0 : std::sin(x) / x;
  ArcIntegrals r;
  r.f1 = T * sinc;
  r.f3 = 0.5 * T * T * sinc_half * sinc_half;
  r.f2 = k * r.f3;
  // (x - sin x) / x^3 = 1/6 - x^2/120 + x^4/5040 - x^6/362880 ...
  const double x2 = x * x;
  const double g = std::abs(x) < 0.1
                       ? 1.0 / 6.0 - x2 / 120.0 + x2 * x2 / 5040.0 - x2 * x2 * x2 / 362880.0
                       : (x - std::sin(x)) / (x2 * x);
  r.f4 = k * T * T * T * g;
  return r;
}

// The motion of a point P (world) under a change of one arc's curvature
// vector along the arc's start frame x (dx) and y (dy) axes, the change
// applying over [0, T] of the arc: integral of R(t) e x (P - p(t)) dt.
void curvatureColumns(const Arc& arc, double T, const Eigen::Vector3d& P, Eigen::Vector3d& dx,
                      Eigen::Vector3d& dy) {
  const ArcIntegrals I = arcIntegrals(arc.curvature, T);
  const Eigen::Vector3d x = arc.R_WS.col(0), y = arc.R_WS.col(1), z = arc.R_WS.col(2);
  const Eigen::Vector3d r = P - arc.p_WS;
  dy = y.cross(T * r - (I.f4 * x + I.f3 * z));
  dx = (I.f1 * x - I.f2 * z).cross(r) + I.f3 * y;
}

struct BendingWorkspace final : KinematicModel::Workspace {
  std::vector<BendingModel::Segment> segments;
  Backbone backbone;
  BendingJacobian jacobian;
};

BendingWorkspace& bendingWorkspace(KinematicModel::Workspace& workspace) {
  assert(dynamic_cast<BendingWorkspace*>(&workspace) != nullptr);
  return static_cast<BendingWorkspace&>(workspace);
}

}  // namespace

// --- PhysicalTubeSet ---------------------------------------------------------

PhysicalTubeSet::PhysicalTubeSet(std::vector<PhysicalTube> tubes) : tubes_(std::move(tubes)) {
  if (tubes_.empty()) throw std::invalid_argument("a robot needs at least one tube");
  const std::size_t n = tubes_.size();
  std::vector<std::pair<Eigen::Index, double>> rows;  // (tube, sign) per row
  std::vector<double> bounds;
  double previous = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const PhysicalTube& t = tubes_[i];
    if (!(t.length > 0.0 && std::isfinite(t.length))) badTube(i, "length must be positive");
    if (!(t.curved_length >= 0.0 && t.curved_length <= t.length))
      badTube(i, "curved_length must be in [0, length]");
    if (!(t.curvature >= 0.0 && std::isfinite(t.curvature)))
      badTube(i, "curvature must be finite and non-negative");
    if (!(t.outer_diameter > 0.0 && std::isfinite(t.outer_diameter)))
      badTube(i, "outer_diameter must be positive");
    if (!(t.inner_diameter >= 0.0 && t.inner_diameter < t.outer_diameter))
      badTube(i, "inner_diameter must be in [0, outer_diameter)");
    if (!(t.youngs_modulus > 0.0 && std::isfinite(t.youngs_modulus)))
      badTube(i, "youngs_modulus must be positive");
    if (!(t.shear_modulus > 0.0 && !std::isnan(t.shear_modulus)))
      badTube(i, "shear_modulus must be positive");
    if (!(t.bendingStiffness() > 0.0 && std::isfinite(t.bendingStiffness())))
      badTube(i, "the bending stiffness E I is not a positive finite number");
    if (std::isnan(t.translation_min) || std::isnan(t.translation_max) ||
        !(t.translation_min <= t.translation_max))
      badTube(i, "translation_min must not exceed translation_max");
    if (t.length < previous)
      badTube(i, "shorter than the tube around it, so its tip cannot reach beyond that one's");
    Tube v;
    v.name = t.name;
    v.curvature = t.curved_length > 0.0 ? t.curvature : 0.0;
    v.outer_diameter = t.outer_diameter;
    // 0 <= l_i <= length_i - length_(i-1) (see the header).
    v.min_length = 0.0;
    v.max_length = t.length - previous;
    if (i == 0) {
      // beta_1 = l_1 - length_1 within [translation_min, translation_max].
      v.min_length = std::max(v.min_length, t.translation_min + t.length);
      v.max_length = std::min(v.max_length, t.translation_max + t.length);
      if (!(v.min_length <= v.max_length))
        badTube(i, "its translation bounds leave no room in [-length, 0]");
    } else {
      // -(l_1 + ... + l_i) <= -(translation_min + length_i), and
      //   l_1 + ... + l_i <= translation_max + length_i.
      if (t.translation_min > -kInf) {
        rows.push_back({static_cast<Eigen::Index>(i), -1.0});
        bounds.push_back(-(t.translation_min + t.length));
      }
      if (t.translation_max < 0.0) {
        rows.push_back({static_cast<Eigen::Index>(i), 1.0});
        bounds.push_back(t.translation_max + t.length);
      }
    }
    views_.push_back(v);
    previous = t.length;
  }
  A_ = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(rows.size()),
                             static_cast<Eigen::Index>(2 * n));
  b_.resize(static_cast<Eigen::Index>(rows.size()));
  for (std::size_t r = 0; r < rows.size(); ++r) {
    for (Eigen::Index j = 0; j <= rows[r].first; ++j)
      A_(static_cast<Eigen::Index>(r), lengthIndex(static_cast<std::size_t>(j))) = rows[r].second;
    b_[static_cast<Eigen::Index>(r)] = bounds[r];
  }
  // The range of each running sum s_i = l_1 + ... + l_i over feasible q:
  // s_i - s_(i-1) in [min_length_i, max_length_i] and s_i in
  // [translation_min_i, translation_max_i] + length_i, propagated forward
  // then backward (exact for such a chain of difference constraints).
  sum_lo_.assign(n, 0.0);
  sum_hi_.assign(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    const double lo = i > 0 ? sum_lo_[i - 1] : 0.0, hi = i > 0 ? sum_hi_[i - 1] : 0.0;
    const PhysicalTube& t = tubes_[i];
    sum_lo_[i] = std::max(lo + views_[i].min_length, t.translation_min + t.length);
    sum_hi_[i] = std::min(hi + views_[i].max_length, t.translation_max + t.length);
    if (!(sum_lo_[i] <= sum_hi_[i]))
      badTube(i, "its translation bounds leave no feasible configuration with the tubes around it");
  }
  for (std::size_t i = n - 1; i-- > 0;) {
    sum_hi_[i] = std::min(sum_hi_[i], sum_hi_[i + 1] - views_[i + 1].min_length);
    sum_lo_[i] = std::max(sum_lo_[i], sum_lo_[i + 1] - views_[i + 1].max_length);
  }
}

void PhysicalTubeSet::project(Configuration& q) const {
  checkConfigurationSize(q, tubes_.size(), "PhysicalTubeSet::project");
  double previous = 0.0;
  for (std::size_t i = 0; i < tubes_.size(); ++i) {
    const double lo = std::max(sum_lo_[i], previous + views_[i].min_length);
    const double hi = std::min(sum_hi_[i], previous + views_[i].max_length);
    const double s = std::min(std::max(previous + length(q, i), lo), hi);
    length(q, i) = s - previous;
    previous = s;
  }
}

std::vector<double> PhysicalTubeSet::translations(const Configuration& q) const {
  std::vector<double> beta(tubes_.size());
  double s = 0.0;
  for (std::size_t i = 0; i < tubes_.size(); ++i) {
    s += length(q, i);
    beta[i] = s - tubes_[i].length;
  }
  return beta;
}

Configuration PhysicalTubeSet::fromBaseValues(const std::vector<double>& beta,
                                              const std::vector<double>& alpha) const {
  if (beta.size() != tubes_.size() || alpha.size() != tubes_.size())
    throw std::invalid_argument("PhysicalTubeSet::fromBaseValues: one beta and alpha per tube");
  Configuration q(static_cast<Eigen::Index>(2 * tubes_.size()));
  double previous = 0.0;
  for (std::size_t i = 0; i < tubes_.size(); ++i) {
    const double s = beta[i] + tubes_[i].length;
    length(q, i) = s - previous;
    rotation(q, i) = alpha[i];
    previous = s;
  }
  return q;
}

// --- BendingModel ------------------------------------------------------------

BendingModel::BendingModel(std::vector<PhysicalTube> tubes, BasePose base)
    : tubes_(std::move(tubes)), base_(std::move(base)) {}

std::unique_ptr<KinematicModel> BendingModel::withBase(const BasePose& base) const {
  return std::make_unique<BendingModel>(tubes_.physical(), base);
}

void BendingModel::segments(const Configuration& q, std::vector<Segment>& out) const {
  checkConfigurationSize(q, tubes_.size(), "BendingModel::segments");
  const std::size_t n = tubes_.size();
  // Breakpoints (position, tube) strictly inside (0, s_N), then the ends.
  struct Break {
    double s;
    int tube;
  };
  Break breaks[64];
  std::vector<Break> many;
  Break* b = breaks;
  if (2 * n + 2 > 64) {
    many.resize(2 * n + 2);
    b = many.data();
  }
  double tips[32];
  std::vector<double> many_tips;
  double* s = tips;
  if (n > 32) {
    many_tips.resize(n);
    s = many_tips.data();
  }
  double sum = 0.0;
  for (std::size_t j = 0; j < n; ++j) s[j] = sum += length(q, j);
  const double end = s[n - 1];
  std::size_t count = 0;
  b[count++] = {0.0, -1};
  for (std::size_t j = 0; j < n; ++j) {
    const double c = s[j] - tubes_.physical(j).curved_length;
    if (s[j] > 0.0 && s[j] < end) b[count++] = {s[j], static_cast<int>(j)};
    if (c > 0.0 && c < end) b[count++] = {c, static_cast<int>(j)};
  }
  std::sort(b + 1, b + count, [](const Break& x, const Break& y) { return x.s < y.s; });
  b[count++] = {end, static_cast<int>(n - 1)};

  out.clear();
  for (std::size_t k = 0; k + 1 < count; ++k) {
    if (!(b[k + 1].s > b[k].s)) continue;
    Segment seg;
    seg.start = b[k].s;
    seg.end = b[k + 1].s;
    seg.start_tube = b[k].tube;
    seg.end_tube = b[k + 1].tube;
    const double mid = 0.5 * (seg.start + seg.end);
    seg.outer = n;
    for (std::size_t j = 0; j < n; ++j) {
      if (!(s[j] > mid)) continue;
      const PhysicalTube& t = tubes_.physical(j);
      const double EI = t.bendingStiffness();
      seg.stiffness += EI;
      seg.outer = std::min(seg.outer, j);
      if (mid > s[j] - t.curved_length && t.curvature > 0.0) {
        const double a = rotation(q, j);
        seg.u += EI * t.curvature * Eigen::Vector2d(-std::sin(a), std::cos(a));
      }
    }
    seg.u /= seg.stiffness;
    out.push_back(seg);
  }
  if (out.empty()) {
    // Nothing in the body: one arc of length 0 at the entry (the base
    // point, which validation still checks).
    Segment seg;
    seg.end_tube = static_cast<int>(n - 1);
    seg.outer = n - 1;
    seg.stiffness = 1.0;
    out.push_back(seg);
  }
}

Backbone BendingModel::backbone(const Configuration& q) const {
  Backbone out;
  BendingWorkspace w;
  backbone(q, w, out);
  return out;
}

std::unique_ptr<KinematicModel::Workspace> BendingModel::makeWorkspace() const {
  return std::make_unique<BendingWorkspace>();
}

void BendingModel::backbone(const Configuration& q, Workspace& workspace, Backbone& out) const {
  BendingWorkspace& w = bendingWorkspace(workspace);
  segments(q, w.segments);
  out.clear();
  out.reserve(w.segments.size());
  Eigen::Matrix3d F = base_.R_WB;  // the torsion-free frame
  Eigen::Vector3d p = base_.p_WB;
  for (const Segment& seg : w.segments) {
    double phi = 0.0;
    Arc arc = detail::curvatureArc(F, p, seg.u, seg.end - seg.start, phi);
    arc.tube = seg.outer;
    p = arc.point(arc.length);
    F = detail::frameAfter(arc, phi);
    out.appendArc(arc);
  }
  out.setTip(F * rotZ(rotation(q, tubes_.size() - 1)), p);
}

const BackboneDerivatives* BendingModel::derivatives(const Configuration& q,
                                                     const Backbone& backbone,
                                                     Workspace& workspace) const {
  BendingWorkspace& w = bendingWorkspace(workspace);
  segments(q, w.segments);
  const auto& arcs = backbone.arcs();
  if (arcs.size() != w.segments.size())
    throw std::invalid_argument("BendingModel::derivatives: the backbone is not this q's");
  BendingJacobian& J = w.jacobian;
  const std::size_t n = tubes_.size();
  const auto m = static_cast<Eigen::Index>(arcs.size());
  const auto dof = static_cast<Eigen::Index>(2 * n);
  J.tip_ = backbone.tip();
  J.arcs_.resize(arcs.size());
  J.dL_.setZero(m, dof);
  J.dux_.setZero(m, dof);
  J.duy_.setZero(m, dof);
  for (Eigen::Index k = 0; k < m; ++k) {
    const Segment& seg = w.segments[static_cast<std::size_t>(k)];
    const Arc& arc = arcs[static_cast<std::size_t>(k)];
    BendingJacobian::ArcData& d = J.arcs_[static_cast<std::size_t>(k)];
    d.arc = arc;
    d.e = arc.point(arc.length);
    d.t = arc.frame(arc.length).col(2);
    // d end / d l_i = [i <= end_tube], likewise the start.
    for (int i = 0; i <= seg.end_tube; ++i) J.dL_(k, lengthIndex(static_cast<std::size_t>(i))) += 1;
    for (int i = 0; i <= seg.start_tube; ++i)
      J.dL_(k, lengthIndex(static_cast<std::size_t>(i))) -= 1;
    // du / d alpha_j in frame coordinates, turned into the arc's start frame
    // (which is the frame turned by phi about z).
    const double phi = detail::bendingDirection(seg.u);
    const double c = std::cos(phi), s = std::sin(phi);
    const double mid = 0.5 * (seg.start + seg.end);
    double tip_s = 0.0;
    for (std::size_t j = 0; j < n; ++j) {
      tip_s += length(q, j);
      const PhysicalTube& t = tubes_.physical(j);
      if (!(tip_s > mid) || !(mid > tip_s - t.curved_length) || !(t.curvature > 0.0)) continue;
      const double a = rotation(q, j);
      const double w_j = t.bendingStiffness() * t.curvature / seg.stiffness;
      const Eigen::Vector2d du(-w_j * std::cos(a), -w_j * std::sin(a));
      J.dux_(k, rotationIndex(j)) = c * du.x() + s * du.y();
      J.duy_(k, rotationIndex(j)) = -s * du.x() + c * du.y();
    }
  }
  return &J;
}

void BendingModel::tipAndJacobian(const Configuration& q, double, Workspace& workspace,
                                  Eigen::Vector3d& tip_W, PointJacobian& J) const {
  BendingWorkspace& w = bendingWorkspace(workspace);
  backbone(q, w, w.backbone);
  tip_W = w.backbone.tip();
  derivatives(q, w.backbone, w);
  w.jacobian.tip(J);
}

// --- BendingJacobian ---------------------------------------------------------

void BendingJacobian::addProximal(std::size_t k, const Eigen::Vector3d& P, PointJacobian& J) const {
  const ArcData& d = arcs_[k];
  const Eigen::Vector3d moved = d.t + d.arc.curvature * d.arc.R_WS.col(1).cross(P - d.e);
  Eigen::Vector3d dx, dy;
  curvatureColumns(d.arc, d.arc.length, P, dx, dy);
  const auto r = static_cast<Eigen::Index>(k);
  J.noalias() += moved * dL_.row(r) + dx * dux_.row(r) + dy * duy_.row(r);
}

void BendingJacobian::addWithin(std::size_t k, const Eigen::Vector3d& P, double T,
                                PointJacobian& J) const {
  Eigen::Vector3d dx, dy;
  curvatureColumns(arcs_[k].arc, T, P, dx, dy);
  const auto r = static_cast<Eigen::Index>(k);
  J.noalias() += dx * dux_.row(r) + dy * duy_.row(r);
}

PointJacobian BendingJacobian::tip() const {
  PointJacobian J;
  tip(J);
  return J;
}

void BendingJacobian::tip(PointJacobian& J) const {
  J.setZero(3, static_cast<Eigen::Index>(dof()));
  if (arcs_.empty()) return;
  const std::size_t m = arcs_.size() - 1;
  for (std::size_t k = 0; k < m; ++k) addProximal(k, tip_, J);
  addWithin(m, tip_, arcs_[m].arc.length, J);
  J.noalias() += arcs_[m].t * dL_.row(static_cast<Eigen::Index>(m));
}

PointJacobian BendingJacobian::point(std::size_t arc, double fraction) const {
  if (arc >= arcs_.size())
    throw std::out_of_range("BendingJacobian::point: arc " + std::to_string(arc) + " of " +
                            std::to_string(arcs_.size()));
  PointJacobian J = PointJacobian::Zero(3, static_cast<Eigen::Index>(dof()));
  const Arc& a = arcs_[arc].arc;
  const double T = fraction * a.length;
  const Eigen::Vector3d P = a.point(T);
  for (std::size_t k = 0; k < arc; ++k) addProximal(k, P, J);
  addWithin(arc, P, T, J);
  J.noalias() += fraction * a.frame(T).col(2) * dL_.row(static_cast<Eigen::Index>(arc));
  return J;
}

void BendingJacobian::addLengthGradient(std::size_t arc, double scale,
                                        Eigen::Ref<Eigen::VectorXd> out) const {
  out += scale * dL_.row(static_cast<Eigen::Index>(arc)).transpose();
}

void BendingJacobian::addSampleGradients(std::size_t arc, const ArcSample* samples,
                                         std::size_t count, Eigen::Ref<Eigen::VectorXd> out) const {
  if (count == 0) return;
  // The samples' own arc, one by one: their motion along it and under its
  // curvature's change up to each sample.
  const ArcData& own = arcs_[arc];
  const auto r = static_cast<Eigen::Index>(arc);
  Eigen::Vector3d F = Eigen::Vector3d::Zero(), M = Eigen::Vector3d::Zero();
  double along = 0.0, gx = 0.0, gy = 0.0;
  for (std::size_t i = 0; i < count; ++i) {
    const ArcSample& s = samples[i];
    F += s.g_W;
    M += s.p_W.cross(s.g_W);
    along += s.fraction * s.g_W.dot(s.tangent_W);
    Eigen::Vector3d dx, dy;
    curvatureColumns(own.arc, s.fraction * own.arc.length, s.p_W, dx, dy);
    gx += s.g_W.dot(dx);
    gy += s.g_W.dot(dy);
  }
  out +=
      along * dL_.row(r).transpose() + gx * dux_.row(r).transpose() + gy * duy_.row(r).transpose();
  // Every arc before: sum_k g_k . (a x P_k + c) = a . (M - o x F) + ..., by
  // the samples' force F = sum g_k and moment M = sum P_k x g_k.
  for (std::size_t k = 0; k < arc; ++k) {
    const ArcData& d = arcs_[k];
    const auto row = static_cast<Eigen::Index>(k);
    const Eigen::Vector3d x = d.arc.R_WS.col(0), y = d.arc.R_WS.col(1), z = d.arc.R_WS.col(2);
    const double L = d.arc.length;
    // Length: g . (t + kappa y x (P - e)).
    const double moved = d.t.dot(F) + d.arc.curvature * y.dot(M - d.e.cross(F));
    // Curvature: g . (A x (P - o) + f3 y) and g . (y x (L (P - o) - I_p)).
    const ArcIntegrals I = arcIntegrals(d.arc.curvature, L);
    const Eigen::Vector3d Mo = M - d.arc.p_WS.cross(F);
    const Eigen::Vector3d A = I.f1 * x - I.f2 * z;
    const Eigen::Vector3d Ip = I.f4 * x + I.f3 * z;
    const double cx = A.dot(Mo) + I.f3 * y.dot(F);
    const double cy = y.dot(L * Mo - Ip.cross(F));
    out += moved * dL_.row(row).transpose() + cx * dux_.row(row).transpose() +
           cy * duy_.row(row).transpose();
  }
}

}  // namespace cannula::kinematics
