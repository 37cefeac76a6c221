#include "cannula/kinematics/cosserat_model.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "curvature_arcs.h"

namespace cannula::kinematics {

using detail::rotZ;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kMaxIntegrations = 80;
constexpr int kMaxSteps = 20000;  // per integration: stiff or huge inputs fail, never hang

// One piece between breakpoints: which tubes are present and precurved
// there, and whose tip (if any) ends it.
struct Piece {
  double start = 0.0, end = 0.0;
  std::vector<char> present, curved;
  int tip_tube = -1;      // the tube whose tip is at `end` (the last of several)
  std::vector<int> tips;  // every tube whose tip is at `end`
};

// The ODE of the twist on one piece (see the header): state y = (psi, w),
// and optionally the sensitivities S = d y / d w(0) (2N x N, column-major
// after y).
class TwistOde {
 public:
  TwistOde(const PhysicalTubeSet& tubes) : n_(tubes.size()) {
    for (std::size_t j = 0; j < n_; ++j) {
      const PhysicalTube& t = tubes.physical(j);
      EI_.push_back(t.bendingStiffness());
      k_.push_back(t.curvature);
      a_.push_back(t.bendingStiffness() * t.curvature / t.torsionalStiffness());
      ek_.push_back(EI_.back() * k_.back());
    }
    g_.assign(n_, 0.0);
    ca_ = a_;
  }
  std::size_t n() const { return n_; }

  void setPiece(const Piece& p) {
    piece_ = &p;
    den_ = 0.0;
    for (std::size_t j = 0; j < n_; ++j)
      if (p.present[j]) den_ += EI_[j];
    for (std::size_t j = 0; j < n_; ++j) g_[j] = EI_[j] * k_[j] / den_;
  }

  // The curvature vector at psi (frame coordinates).
  Eigen::Vector2d curvature(const Eigen::Ref<const Eigen::VectorXd>& psi) const {
    Eigen::Vector2d u = Eigen::Vector2d::Zero();
    for (std::size_t j = 0; j < n_; ++j)
      if (piece_->curved[j])
        u += EI_[j] * k_[j] * Eigen::Vector2d(-std::sin(psi[j]), std::cos(psi[j]));
    return u / den_;
  }

  /// Scales every torsional compliance 1 / (G J) (the continuation of
  /// twist(): 0 is the bending model, 1 the tubes as given).
  void setCompliance(double scale) {
    compliance_ = scale;
    for (std::size_t j = 0; j < n_; ++j) ca_[j] = compliance_ * a_[j];
  }

  /// The ingredients of d f / d y at one state: cos and sin of every curved
  /// tube's psi and the curvature u (2 n + 2 values: cos, sin, u_x, u_y).
  std::size_t stageSize() const { return 2 * n_ + 2; }

  // The (psi, w) part of f(y) into dy[0, 2N), keeping in `stage` what the
  // sensitivities' part needs (stageSize() values); NC tubes, or n_ for
  // NC = 0 (Stepper unrolls up to four). Raw storage, and the same
  // operations in the same order as the Eigen expressions they replace.
  template <std::size_t NC>
  void evalStateN(const double* y, double* dy, double* stage) const {
    const std::size_t n = NC > 0 ? NC : n_;
    // cos and sin of every curved tube's psi, once per evaluation (the sines
    // and cosines were most of the model's time).
    double* cs = stage;
    double* sn = stage + n;
    const char* present = piece_->present.data();
    const char* curved = piece_->curved.data();
    double ux = 0.0, uy = 0.0;
    for (std::size_t j = 0; j < n; ++j) {
      if (!curved[j]) continue;
      const double psi = y[j];
      const double c = std::cos(psi), s = std::sin(psi);  // one sincos
      cs[j] = c;
      sn[j] = s;
      ux += ek_[j] * -s;
      uy += ek_[j] * c;
    }
    ux /= den_;
    uy /= den_;
    stage[2 * n] = ux;
    stage[2 * n + 1] = uy;
    for (std::size_t j = 0; j < n; ++j) {
      if (!present[j]) {
        dy[j] = 0.0;
        dy[n + j] = 0.0;
        continue;
      }
      dy[j] = y[n + j];
      dy[n + j] = curved[j] ? ca_[j] * (cs[j] * ux + sn[j] * uy) : 0.0;
    }
  }

  // The sensitivities' part dS = A S of f (2N x N each, column-major) from
  // the stage evalStateN() kept.
  template <std::size_t NC>
  void evalSensitivitiesN(const double* stage, const double* S, double* dS) const {
    const std::size_t n = NC > 0 ? NC : n_;
    const double* cs = stage;
    const double* sn = stage + n;
    const double ux = stage[2 * n], uy = stage[2 * n + 1];
    const char* present = piece_->present.data();
    const char* curved = piece_->curved.data();
    // dS = A S with A = d f / d y: the psi rows copy the w rows of S (tubes
    // present); the w rows are sum_m d w_j' / d psi_m times the psi rows.
    // S(i, c) = S[i + 2 N c].
    const std::size_t rows = 2 * n;
    for (std::size_t j = 0; j < n; ++j) {
      double* out = dS + n + j;
      if (!present[j]) {
        for (std::size_t col = 0; col < n; ++col) dS[j + rows * col] = out[rows * col] = 0.0;
        continue;
      }
      for (std::size_t col = 0; col < n; ++col) dS[j + rows * col] = S[n + j + rows * col];
      if (!curved[j]) {
        for (std::size_t col = 0; col < n; ++col) out[rows * col] = 0.0;
        continue;
      }
      const double c = cs[j], s = sn[j];
      const double aj = ca_[j];
      const double own = aj * (-s * ux + c * uy);
      for (std::size_t col = 0; col < n; ++col) out[rows * col] = own * S[j + rows * col];
      for (std::size_t m = 0; m < n; ++m) {
        if (!curved[m]) continue;
        // d u / d psi_m = g (-cos psi_m, -sin psi_m).
        const double coef = aj * g_[m] * (c * cs[m] + s * sn[m]);
        for (std::size_t col = 0; col < n; ++col) out[rows * col] -= coef * S[m + rows * col];
      }
    }
  }

 private:
  std::size_t n_;
  std::vector<double> EI_, k_, a_;
  // Per piece: E I k, E I k / den (d u / d psi's factor), compliance * a.
  std::vector<double> ek_, g_, ca_;
  const Piece* piece_ = nullptr;
  double den_ = 1.0;
  double compliance_ = 1.0;
};

// Dormand-Prince 5(4), error controlled on psi and w and (when stepped) the
// sensitivities: psi absolutely in radians, w scaled by `w_scale` to radians
// and relative to its size, the sensitivities relative to theirs.
struct Stepper {
  double tolerance;
  double w_scale;
  std::size_t n;
  // Each stage's ingredients of d f / d y (TwistOde::evalState()).
  std::vector<double> stages;

  // One attempted step of size h from y; returns the error ratio (<= 1: accept).
  // k[0] must hold f(y) when `have_k0` (first same as last: after an accepted
  // step it is the last step's k[6], after a rejected one still f(y)). With
  // `sens`, the error control covers the sensitivities too.
  double step(const TwistOde& f, const Eigen::VectorXd& y, double h, bool sens,
              Eigen::VectorXd& out, Eigen::VectorXd k[8], bool have_k0) {
    switch (n) {
      case 1:
        return stepN<1>(f, y, h, sens, out, k, have_k0);
      case 2:
        return stepN<2>(f, y, h, sens, out, k, have_k0);
      case 3:
        return stepN<3>(f, y, h, sens, out, k, have_k0);
      case 4:
        return stepN<4>(f, y, h, sens, out, k, have_k0);
      default:
        return stepN<0>(f, y, h, sens, out, k, have_k0);
    }
  }

  // NC tubes, or n for NC = 0.
  template <std::size_t NC>
  double stepN(const TwistOde& f, const Eigen::VectorXd& y, double h, bool sens,
               Eigen::VectorXd& out, Eigen::VectorXd k[8], bool have_k0) {
    static constexpr double a21 = 1.0 / 5, a31 = 3.0 / 40, a32 = 9.0 / 40, a41 = 44.0 / 45,
                            a42 = -56.0 / 15, a43 = 32.0 / 9, a51 = 19372.0 / 6561,
                            a52 = -25360.0 / 2187, a53 = 64448.0 / 6561, a54 = -212.0 / 729,
                            a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247,
                            a64 = 49.0 / 176, a65 = -5103.0 / 18656, b1 = 35.0 / 384,
                            b3 = 500.0 / 1113, b4 = 125.0 / 192, b5 = -2187.0 / 6784,
                            b6 = 11.0 / 84, e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920,
                            e5 = -17253.0 / 339200, e6 = 22.0 / 525, e7 = -1.0 / 40;
    const std::size_t nn = NC > 0 ? NC : n;
    const std::size_t m = 2 * nn, size = m + 2 * nn * nn;
    const std::size_t ss = f.stageSize();
    stages.resize(7 * ss);
    double* st = stages.data();
    const double* __restrict Y = y.data();
    double* __restrict t = k[7].data();
    double* __restrict o = out.data();
    double* __restrict k0 = k[0].data();
    double* __restrict k1 = k[1].data();
    double* __restrict k2 = k[2].data();
    double* __restrict k3 = k[3].data();
    double* __restrict k4 = k[4].data();
    double* __restrict k5 = k[5].data();
    double* __restrict k6 = k[6].data();
    // The stages over [lo, hi): (psi, w) first, then (accepted) the
    // sensitivities.
    const auto s1 = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i) t[i] = Y[i] + (h * a21) * k0[i];
    };
    const auto s2 = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i) t[i] = Y[i] + h * (a31 * k0[i] + a32 * k1[i]);
    };
    const auto s3 = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i)
        t[i] = Y[i] + h * (a41 * k0[i] + a42 * k1[i] + a43 * k2[i]);
    };
    const auto s4 = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i)
        t[i] = Y[i] + h * (a51 * k0[i] + a52 * k1[i] + a53 * k2[i] + a54 * k3[i]);
    };
    const auto s5 = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i)
        t[i] = Y[i] + h * (a61 * k0[i] + a62 * k1[i] + a63 * k2[i] + a64 * k3[i] + a65 * k4[i]);
    };
    const auto s6 = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i)
        o[i] = Y[i] + h * (b1 * k0[i] + b3 * k2[i] + b4 * k3[i] + b5 * k4[i] + b6 * k5[i]);
    };
    if (!have_k0) {
      f.template evalStateN<NC>(Y, k0, st);
      if (sens) f.template evalSensitivitiesN<NC>(st, Y + m, k0 + m);
    }
    s1(0, m);
    f.template evalStateN<NC>(t, k1, st + ss);
    s2(0, m);
    f.template evalStateN<NC>(t, k2, st + 2 * ss);
    s3(0, m);
    f.template evalStateN<NC>(t, k3, st + 3 * ss);
    s4(0, m);
    f.template evalStateN<NC>(t, k4, st + 4 * ss);
    s5(0, m);
    f.template evalStateN<NC>(t, k5, st + 5 * ss);
    s6(0, m);
    f.template evalStateN<NC>(o, k6, st + 6 * ss);
    if (sens) {
      // The sensitivities under the same error control: the Jacobian of
      // the shooting and the stability determinant are built from them, and
      // steps sized for (psi, w) alone can leave them wrong enough to flip
      // the determinant's sign.
      s1(m, size);
      f.template evalSensitivitiesN<NC>(st + ss, t + m, k1 + m);
      s2(m, size);
      f.template evalSensitivitiesN<NC>(st + 2 * ss, t + m, k2 + m);
      s3(m, size);
      f.template evalSensitivitiesN<NC>(st + 3 * ss, t + m, k3 + m);
      s4(m, size);
      f.template evalSensitivitiesN<NC>(st + 4 * ss, t + m, k4 + m);
      s5(m, size);
      f.template evalSensitivitiesN<NC>(st + 5 * ss, t + m, k5 + m);
      s6(m, size);
      f.template evalSensitivitiesN<NC>(st + 6 * ss, o + m, k6 + m);
    }
    // The embedded error estimate of component i.
    const auto error = [&](std::size_t i) {
      return h * (e1 * k0[i] + e3 * k2[i] + e4 * k3[i] + e5 * k4[i] + e6 * k5[i] + e7 * k6[i]);
    };
    double ratio = 0.0;
    for (std::size_t i = 0; i < m; ++i) {
      const double scale = i < nn ? 1.0 : w_scale;
      const double e = error(i);
      // Angles absolutely (so turning every tube alike changes no step),
      // rates relative to their size.
      const double size_i = i < nn ? 0.0 : scale * std::max(std::abs(Y[i]), std::abs(o[i]));
      const double bound = tolerance * (1.0 + size_i);
      ratio = std::max(ratio, std::abs(e) * scale / bound);
    }
    if (sens) {
      // d psi / d w(0) is a length: scaled by 1 / w_scale to radians;
      // d w / d w(0) is a pure number. Both relative to their size.
      for (std::size_t i = m; i < size; ++i) {
        const double scale = (i - m) % m < nn ? 1.0 / w_scale : 1.0;
        const double e = error(i);
        const double bound = tolerance * (1.0 + scale * std::max(std::abs(Y[i]), std::abs(o[i])));
        ratio = std::max(ratio, std::abs(e) * scale / bound);
      }
    }
    if (!std::isfinite(ratio)) return std::numeric_limits<double>::infinity();
    return ratio;
  }
};

// The pieces of q from the entry to the distal tip.
std::vector<Piece> piecesOf(const PhysicalTubeSet& tubes, const Configuration& q,
                            std::vector<double>& tip_s) {
  const std::size_t n = tubes.size();
  tip_s.assign(n, 0.0);
  double sum = 0.0;
  for (std::size_t j = 0; j < n; ++j) tip_s[j] = sum += length(q, j);
  const double end = tip_s[n - 1];
  std::vector<double> b = {0.0, end};
  for (std::size_t j = 0; j < n; ++j) {
    const double c = tip_s[j] - tubes.physical(j).curved_length;
    if (tip_s[j] > 0.0 && tip_s[j] < end) b.push_back(tip_s[j]);
    if (c > 0.0 && c < end) b.push_back(c);
  }
  std::sort(b.begin(), b.end());
  b.erase(std::unique(b.begin(), b.end()), b.end());
  std::vector<Piece> out;
  for (std::size_t k = 0; k + 1 < b.size(); ++k) {
    Piece p;
    p.start = b[k];
    p.end = b[k + 1];
    const double mid = 0.5 * (p.start + p.end);
    p.present.assign(n, 0);
    p.curved.assign(n, 0);
    for (std::size_t j = 0; j < n; ++j) {
      p.present[j] = tip_s[j] > mid;
      p.curved[j] = p.present[j] && tubes.physical(j).curvature > 0.0 &&
                    mid > tip_s[j] - tubes.physical(j).curved_length;
      if (tip_s[j] == p.end) p.tips.push_back(static_cast<int>(j));
    }
    out.push_back(p);
  }
  return out;
}

// The arc of curvature vector u and length `length` from p in the
// torsion-free frame F, advancing F and p to its end: curvatureArc(), then
// Arc::point() and frameAfter() at its end, with each sine and cosine taken
// once (the same numbers: cos(-phi) = cos(phi), sin(-phi) = -sin(phi), and
// one sincos gives what sin and cos give).
Arc chainArc(Eigen::Matrix3d& F, Eigen::Vector3d& p, const Eigen::Vector2d& u, double length) {
  const double phi = detail::bendingDirection(u);
  const double c = std::cos(phi), s = std::sin(phi);
  Eigen::Matrix3d Rz, Rz_back;
  Rz << c, -s, 0, s, c, 0, 0, 0, 1;       // rotZ(phi)
  Rz_back << c, s, 0, -s, c, 0, 0, 0, 1;  // rotZ(-phi)
  Arc arc;
  arc.R_WS = F * Rz;
  arc.p_WS = p;
  arc.curvature = u.norm();
  arc.length = length;
  const double k = arc.curvature, a = k * length;
  const double ca = std::cos(a), sa = std::sin(a);
  if (k == 0.0) {
    p = arc.p_WS + arc.R_WS.col(2) * length;
  } else {
    // (1 - cos a) / k written as 2 sin^2(a/2) / k, as Arc::point() does.
    const double h = std::sin(0.5 * a);
    const Eigen::Vector3d local(2.0 * h * h / k, 0.0, sa / k);
    p = arc.p_WS + arc.R_WS * local;
  }
  Eigen::Matrix3d Ry;
  Ry << ca, 0, sa, 0, 1, 0, -sa, 0, ca;
  const Eigen::Matrix3d end = arc.R_WS * Ry;  // Arc::frame(length)
  F = end * Rz_back;
  return arc;
}

}  // namespace

std::unique_ptr<KinematicModel> CosseratModel::withBase(const BasePose& base) const {
  return std::make_unique<CosseratModel>(tubes_.physical(), base, options_);
}

CosseratModel::CosseratModel(std::vector<PhysicalTube> tubes, BasePose base,
                             CosseratOptions options)
    : tubes_(std::move(tubes)), base_(std::move(base)), options_(options) {
  if (!(options_.tolerance > 0.0 && options_.tolerance < 1.0))
    throw std::invalid_argument("cosserat: tolerance must be in (0, 1)");
  if (!(options_.max_step >= 0.0 && std::isfinite(options_.max_step)))
    throw std::invalid_argument("cosserat: max_step must be a finite number >= 0");
  if (!(options_.residual_tolerance > 0.0 && std::isfinite(options_.residual_tolerance)))
    throw std::invalid_argument("cosserat: residual_tolerance must be positive");
  if (options_.max_iterations < 1)
    throw std::invalid_argument("cosserat: max_iterations must be at least 1");
  max_step_ = options_.max_step;
  if (max_step_ == 0.0) {
    double k = 0.0, longest = 0.0;
    for (std::size_t j = 0; j < tubes_.size(); ++j) {
      k = std::max(k, tubes_.physical(j).curvature);
      longest = std::max(longest, tubes_.physical(j).length);
    }
    max_step_ = k > 0.0 ? 0.125 / k : 0.1 * longest;
  }
}

TwistSolution CosseratModel::twist(const Configuration& q) const { return solveTwist(q, nullptr); }

TwistSolution CosseratModel::twist(const Configuration& q, const Eigen::VectorXd& start) const {
  TwistSolution warm = solveTwist(q, &start);
  // From the neighbour's rates or, failing that, exactly twist(q)'s solve
  // (with its own budget of integrations).
  return warm.converged ? warm : solveTwist(q, nullptr);
}

TwistSolution CosseratModel::solveTwist(const Configuration& q,
                                        const Eigen::VectorXd* start) const {
  checkConfigurationSize(q, tubes_.size(), "CosseratModel::twist");
  const std::size_t n = tubes_.size();
  const auto N = static_cast<Eigen::Index>(n);
  std::vector<double> tip_s;
  const std::vector<Piece> pieces = piecesOf(tubes_, q, tip_s);
  const std::vector<double> beta = tubes_.translations(q);
  const double L = std::max(tip_s[n - 1], 1e-300);
  TwistOde ode(tubes_);
  Stepper stepper{options_.tolerance, L, n, {}};

  // Integrates from the entry with initial rates x: the residuals and their
  // Jacobian. Every integration keeps its accepted states in `trial` (arc
  // length and the whole state per node, and the number of nodes at each
  // piece's end); the solution's nodes and determinants are replayed from
  // the states of the x it settles on (the step sequence depends on x
  // alone), instead of integrating that x once more.
  TwistSolution sol;
  int integrations = 0;
  const Eigen::Index size = 2 * N + 2 * N * N;
  const auto stride = static_cast<std::size_t>(1 + size);
  struct Record {
    std::vector<double> nodes;       // per node: s, then y
    std::vector<std::size_t> piece;  // nodes recorded at each piece's end
  };
  Record trial, accepted;
  // The integration's storage, allocated once per solve.
  Eigen::VectorXd y(size), k[8], next(size);
  for (Eigen::VectorXd& v : k) v.resize(size);
  std::vector<char> ended(n, 0);
  const auto recordNode = [&](double s) {
    trial.nodes.push_back(s);
    trial.nodes.insert(trial.nodes.end(), y.data(), y.data() + size);
  };
  const auto integrate = [&](const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd& J) {
    // A bounded effort: a configuration the shooting cannot solve in this
    // many integrations is infeasible (an answer within milliseconds).
    if (++integrations > kMaxIntegrations) return false;
    const bool sens = true;
    y.setZero();
    for (Eigen::Index j = 0; j < N; ++j) {
      y[j] = rotation(q, static_cast<std::size_t>(j)) - beta[static_cast<std::size_t>(j)] * x[j];
      y[N + j] = x[j];
      y[2 * N + j * 2 * N + j] = -beta[static_cast<std::size_t>(j)];  // d psi_j / d x_j
      y[2 * N + j * 2 * N + N + j] = 1.0;                             // d w_j / d x_j
    }
    r.resize(N);
    J.resize(N, N);
    std::fill(ended.begin(), ended.end(), 0);
    const auto freeze = [&](int j) {
      const Eigen::Map<const Eigen::MatrixXd> S(y.data() + 2 * N, 2 * N, N);
      r[j] = y[N + j];
      J.row(j) = S.row(N + j);
      ended[static_cast<std::size_t>(j)] = 1;
    };
    // Tubes whose tip is at the entry.
    for (std::size_t j = 0; j < n; ++j)
      if (tip_s[j] <= 0.0) freeze(static_cast<int>(j));
    trial.nodes.clear();
    trial.piece.clear();
    recordNode(0.0);
    double h = max_step_;
    int attempts = 0;  // steps tried, this integration
    for (const Piece& p : pieces) {
      ode.setPiece(p);
      bool have_k0 = false;  // k[0] = f(y) on this piece
      double s = p.start;
      while (s < p.end) {
        if (++attempts > kMaxSteps) return false;
        const double step = std::min(h, p.end - s);
        const double ratio = stepper.step(ode, y, step, sens, next, k, have_k0);
        have_k0 = true;
        if (!(ratio <= 1.0)) {
          h = step * std::max(0.1, 0.9 * std::pow(ratio, -0.2));
          if (!(h > 1e-14 * L)) return false;
          continue;
        }
        y.swap(next);
        k[0].swap(k[6]);  // f(y) at the new y
        s = step == p.end - s ? p.end : s + step;
        h = step * std::min(5.0, std::max(0.2, 0.9 * std::pow(std::max(ratio, 1e-10), -0.2)));
        recordNode(s);
      }
      for (int j : p.tips) freeze(j);
      trial.piece.push_back(trial.nodes.size() / stride);
    }
    for (std::size_t j = 0; j < n; ++j)
      if (!ended[j]) freeze(static_cast<int>(j));
    return r.allFinite() && J.allFinite();
  };

  // Newton's method from x at the ODE's current compliance, damped by
  // halving; true when the residual is within tolerance. `accepted` holds
  // the states of the integration of x.
  Eigen::VectorXd r, r2, x2, dx;
  Eigen::MatrixXd J, J2;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(N, N);
  int it = 0;
  const auto newton = [&](Eigen::VectorXd& x) {
    if (!integrate(x, r, J)) return false;
    std::swap(accepted, trial);
    double norm = r.cwiseAbs().maxCoeff() * L;
    for (int k = 0; norm > options_.residual_tolerance; ++k) {
      if (k >= options_.max_iterations) return false;
      ++it;
      lu.compute(J);
      if (lu.rank() < N) return false;
      dx = lu.solve(-r);
      double t = 1.0;
      bool moved = false;
      for (int h = 0; h < 8 && !moved; ++h, t *= 0.5) {
        x2 = x + t * dx;
        if (!integrate(x2, r2, J2)) continue;
        const double n2 = r2.cwiseAbs().maxCoeff() * L;
        if (n2 < norm) {
          x = x2, r = r2, J = J2, norm = n2;
          std::swap(accepted, trial);
          moved = true;
        }
      }
      if (!moved) return false;
    }
    return true;
  };
  Eigen::VectorXd x = Eigen::VectorXd::Zero(N);
  const bool warm = start != nullptr && start->size() == N && start->allFinite();
  if (warm) x = *start;  // a neighbour's rates (twist(q, start)): Newton alone
  bool solved = newton(x);
  if (!solved && !warm) {
    // Continuation in the torsional compliance from the bending model's
    // solution (twist rates 0 as compliance -> 0), warm-starting each step
    // from the last with rates scaled like the compliance.
    x.setZero();
    double previous = 0.0;
    solved = true;
    for (const double scale : {1e-4, 1e-3, 1e-2, 0.03, 0.1, 0.2, 0.4, 0.7, 1.0}) {
      if (previous > 0.0) x *= scale / previous;
      ode.setCompliance(scale);
      if (!newton(x)) {
        solved = false;
        break;
      }
      previous = scale;
    }
    ode.setCompliance(1.0);
  }
  sol.iterations = it;
  sol.initial_rate = x;
  if (!solved) return sol;
  // The final integration, as a replay of the last evaluation of x (the
  // same steps, so the same residual); it counts as an integration as it
  // did when it was one.
  if (++integrations > kMaxIntegrations) return sol;
  // The nodes with the running determinant of d w / d x (rows frozen at each
  // tube's tip).
  const std::size_t nodes = accepted.nodes.size() / stride;
  const auto state = [&](std::size_t i) { return accepted.nodes.data() + i * stride; };
  Eigen::MatrixXd frozen(N, N);
  std::fill(ended.begin(), ended.end(), 0);
  const double* yi = state(0) + 1;
  const auto freeze = [&](int j) {
    const Eigen::Map<const Eigen::MatrixXd> S(yi + 2 * N, 2 * N, N);
    J.row(j) = S.row(N + j);
    ended[static_cast<std::size_t>(j)] = 1;
  };
  const auto runningDeterminant = [&]() {
    const Eigen::Map<const Eigen::MatrixXd> S(yi + 2 * N, 2 * N, N);
    for (Eigen::Index j = 0; j < N; ++j)
      if (ended[static_cast<std::size_t>(j)])
        frozen.row(j) = J.row(j);
      else
        frozen.row(j) = S.row(N + j);
    return frozen.determinant();
  };
  for (std::size_t j = 0; j < n; ++j)
    if (tip_s[j] <= 0.0) freeze(static_cast<int>(j));
  sol.s.assign(1, 0.0);
  sol.psi.assign(1, Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(yi, N)));
  sol.w.assign(1, Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(yi + N, N)));
  sol.min_determinant = runningDeterminant();
  sol.s.reserve(nodes);
  sol.psi.reserve(nodes);
  sol.w.reserve(nodes);
  std::size_t i = 1;
  for (std::size_t k = 0; k < pieces.size(); ++k) {
    const Piece& p = pieces[k];
    for (; i < accepted.piece[k]; ++i) {
      const double s = state(i)[0];
      yi = state(i) + 1;
      sol.s.push_back(s);
      sol.psi.emplace_back(Eigen::Map<const Eigen::VectorXd>(yi, N));
      sol.w.emplace_back(Eigen::Map<const Eigen::VectorXd>(yi + N, N));
      if (s < p.end) sol.min_determinant = std::min(sol.min_determinant, runningDeterminant());
    }
    for (int j : p.tips) freeze(j);
    sol.min_determinant = std::min(sol.min_determinant, runningDeterminant());
  }
  sol.residual = r.cwiseAbs().maxCoeff() * L;
  sol.converged = sol.residual <= options_.residual_tolerance;
  sol.stable = sol.converged && sol.min_determinant > 0.0;
  return sol;
}

Backbone CosseratModel::backboneOf(const Configuration& q, const TwistSolution& sol) const {
  Backbone out;
  const std::size_t n = tubes_.size();
  if (!sol.converged) {
    // No backbone: NaN everywhere, which no validation accepts.
    Arc arc;
    arc.R_WS = base_.R_WB;
    arc.p_WS.setConstant(kNaN);
    out.appendArc(arc);
    out.setTip(base_.R_WB, Eigen::Vector3d::Constant(kNaN));
    out.setUncertainty(kNaN);
    out.setStable(false);
    return out;
  }
  const double innermost = sol.psi.back()[static_cast<Eigen::Index>(n - 1)];
  if (sol.s.size() < 2) {
    // The whole cannula is behind the entry: the base point alone.
    Arc arc;
    arc.R_WS = base_.R_WB;
    arc.p_WS = base_.p_WB;
    arc.tube = n - 1;
    out.appendArc(arc);
    out.setTip(base_.R_WB * rotZ(innermost), base_.p_WB);
    out.setStable(sol.stable);
    return out;
  }
  std::vector<double> tip_s;
  const std::vector<Piece> pieces = piecesOf(tubes_, q, tip_s);
  TwistOde ode(tubes_);
  // Two second-order chains: midpoint curvature (the backbone) and the mean
  // of the end curvatures (the comparison for the uncertainty).
  Eigen::Matrix3d F = base_.R_WB, G = base_.R_WB;
  Eigen::Vector3d p = base_.p_WB, g = base_.p_WB;
  double gap = 0.0;
  std::size_t piece = 0;
  // At most about a million arcs, whatever max_step says.
  const double arc_step = std::max(max_step_, sol.s.back() / 1e6);
  const auto N = static_cast<Eigen::Index>(n);
  Eigen::VectorXd psi_at(N);
  for (std::size_t i = 0; i + 1 < sol.s.size(); ++i) {
    const double a = sol.s[i], b = sol.s[i + 1], h = b - a;
    if (!(h > 0.0)) continue;
    while (piece + 1 < pieces.size() && pieces[piece].end <= 0.5 * (a + b)) ++piece;
    ode.setPiece(pieces[piece]);
    std::size_t outer = n - 1;
    for (std::size_t j = 0; j < n; ++j)
      if (pieces[piece].present[j]) {
        outer = j;
        break;
      }
    // psi between the nodes by cubic Hermite interpolation of psi and w.
    const Eigen::VectorXd &psi0 = sol.psi[i], &w0 = sol.w[i], &psi1 = sol.psi[i + 1],
                          &w1 = sol.w[i + 1];
    const auto psiAt = [&](double tau) -> const Eigen::VectorXd& {
      const double t2 = tau * tau, t3 = t2 * tau;
      const double c0 = 2 * t3 - 3 * t2 + 1, c1 = (t3 - 2 * t2 + tau) * h, c2 = -2 * t3 + 3 * t2,
                   c3 = (t3 - t2) * h;
      for (Eigen::Index j = 0; j < N; ++j)
        psi_at[j] = c0 * psi0[j] + c1 * w0[j] + c2 * psi1[j] + c3 * w1[j];
      return psi_at;
    };
    const int m = static_cast<int>(std::min(1e6, std::ceil(h / arc_step - 1e-9)));
    const double sub = h / std::max(1, m);
    // The curvature at each sub-arc's start is the last one's end.
    Eigen::Vector2d u_start = ode.curvature(psiAt(0.0));
    for (int k = 0; k < std::max(1, m); ++k) {
      const double t0 = double(k) / std::max(1, m), t1 = double(k + 1) / std::max(1, m);
      const Eigen::Vector2d u = ode.curvature(psiAt(0.5 * (t0 + t1)));
      const Eigen::Vector2d u_end = ode.curvature(psiAt(t1));
      const Eigen::Vector2d u_ends = 0.5 * (u_start + u_end);
      u_start = u_end;
      Arc arc = chainArc(F, p, u, sub);
      arc.tube = outer;
      out.appendArc(arc);
      chainArc(G, g, u_ends, sub);
      gap = std::max(gap, (p - g).norm());
    }
  }
  out.setTip(F * rotZ(innermost), p);
  out.setUncertainty(2.0 * gap + options_.tolerance * sol.s.back());
  out.setStable(sol.stable);
  return out;
}

Backbone CosseratModel::backbone(const Configuration& q) const { return backboneOf(q, twist(q)); }

namespace {

struct TwistWorkspace final : KinematicModel::Workspace {
  Configuration q;       // the last configuration backbone() solved
  Eigen::VectorXd rate;  // its initial rates (empty: not converged)
};

TwistWorkspace& twistWorkspace(KinematicModel::Workspace& workspace) {
  // Only CosseratModel::makeWorkspace() makes these (the interface's contract).
  assert(dynamic_cast<TwistWorkspace*>(&workspace) != nullptr);
  return static_cast<TwistWorkspace&>(workspace);
}

}  // namespace

std::unique_ptr<KinematicModel::Workspace> CosseratModel::makeWorkspace() const {
  return std::make_unique<TwistWorkspace>();
}

void CosseratModel::backbone(const Configuration& q, Workspace& workspace, Backbone& out) const {
  TwistWorkspace& w = twistWorkspace(workspace);
  const TwistSolution sol = twist(q);
  w.q = q;
  if (sol.converged) {
    w.rate = sol.initial_rate;
  } else {
    w.rate.resize(0);
  }
  out = backboneOf(q, sol);
}

void CosseratModel::backboneNear(const Configuration& q, const Configuration& reference,
                                 Workspace& workspace, Backbone& out) const {
  TwistWorkspace& w = twistWorkspace(workspace);
  if (w.rate.size() == 0 || w.q.size() != reference.size() || w.q != reference) {
    out = backbone(q);
    return;
  }
  out = backboneOf(q, twist(q, w.rate));
}

}  // namespace cannula::kinematics
