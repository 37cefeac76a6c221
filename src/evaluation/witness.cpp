#include "cannula/evaluation/witness.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <thread>
#include <utility>

#include "cannula/io/scene.h"
#include "cannula/planner/cost.h"

namespace cannula::evaluation {

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kTwoPi = 6.283185307179586476925286766559;

double seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

constexpr int kPrimes[32] = {2,  3,  5,  7,  11, 13, 17, 19, 23, 29,  31,  37,  41,  43,  47,  53,
                             59, 61, 67, 71, 73, 79, 83, 89, 97, 101, 103, 107, 109, 113, 127, 131};

// Halton with every digit of every dimension permuted (random-digit
// scrambling): permutation (d, k) applies to digit k of dimension d, over
// enough digits to reach double precision.
class Halton {
 public:
  Halton(int dims, std::uint64_t seed) : perms_(static_cast<std::size_t>(dims)) {
    if (dims < 1 || dims > 32) throw std::invalid_argument("scrambledHalton: dims must be 1 to 32");
    for (int d = 0; d < dims; ++d) {
      const int b = kPrimes[d];
      const int levels = static_cast<int>(std::ceil(52.0 / std::log2(double(b))));
      std::uint64_t state = seed * 0x100000001B3ULL + std::uint64_t(d) * 0x9E37ULL + 17;
      for (int k = 0; k < levels; ++k) {
        std::vector<int> p(static_cast<std::size_t>(b));
        for (int i = 0; i < b; ++i) p[static_cast<std::size_t>(i)] = i;
        for (int i = b - 1; i > 0; --i)
          std::swap(p[static_cast<std::size_t>(i)],
                    p[static_cast<std::size_t>(splitmix64(state) % std::uint64_t(i + 1))]);
        perms_[static_cast<std::size_t>(d)].push_back(std::move(p));
      }
    }
  }
  int dims() const { return static_cast<int>(perms_.size()); }
  void point(std::uint64_t index, double* out) const {
    for (std::size_t d = 0; d < perms_.size(); ++d) {
      const std::uint64_t b = static_cast<std::uint64_t>(kPrimes[d]);
      const double inv = 1.0 / double(b);
      double scale = inv, v = 0.0;
      std::uint64_t i = index;
      for (const std::vector<int>& p : perms_[d]) {
        v += scale * p[static_cast<std::size_t>(i % b)];
        i /= b;
        scale *= inv;
      }
      out[d] = std::min(v, std::nextafter(1.0, 0.0));
    }
  }

 private:
  std::vector<std::vector<std::vector<int>>> perms_;
};

int threadCount(int requested) {
  if (requested > 0) return requested;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Runs body(i) for i in [0, n) on `threads` threads (atomic work counter).
template <typename Body>
void parallelFor(std::size_t n, int threads, Body&& body) {
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t i; (i = next.fetch_add(1)) < n;) body(i);
  };
  const int t =
      static_cast<int>(std::min<std::size_t>(std::size_t(threads), std::max<std::size_t>(n, 1)));
  std::vector<std::thread> pool;
  for (int k = 1; k < t; ++k) pool.emplace_back(worker);
  worker();
  for (std::thread& th : pool) th.join();
}

}  // namespace

Eigen::VectorXd scrambledHalton(std::uint64_t index, int dims, std::uint64_t seed) {
  const Halton h(dims, seed);
  Eigen::VectorXd out(dims);
  h.point(index, out.data());
  return out;
}

const char* witnessVerdictName(WitnessVerdict verdict) {
  switch (verdict) {
    case WitnessVerdict::kReachable:
      return "reachable";
    case WitnessVerdict::kNoSampleNear:
      return "no sample near";
    case WitnessVerdict::kCandidatesExhausted:
      return "candidates exhausted";
    case WitnessVerdict::kBudget:
      return "budget";
  }
  return "?";
}

struct Witness::Impl {
  const kinematics::KinematicModel& model;
  const geometry::ObstacleSet& obstacles;
  WitnessOptions options;
  planner::CostFunction cost;
  planner::ValidationOptions certify, full;
  Halton halton;
  std::vector<double> lo, hi;  // per tube: sampled length range
  double length_scale = 1.0;   // mean sampled length range: lengths are normalised by it
  double radius = 0.0;
  std::vector<float> tips;  // 3 per sample
  double setup_s = 0.0;

  Impl(const Problem& p, WitnessOptions o)
      : model(p.model),
        obstacles(p.obstacles),
        options(o),
        cost(p.model, p.cost_obstacles, p.scene.planner.spacing, p.scene.planner.barrier_distance),
        halton(static_cast<int>(p.model.dof()), o.seed) {
    certify.tolerance = p.scene.planner.tolerance;
    certify.clearance = p.scene.clearance;
    certify.spacing = p.scene.planner.spacing;
    certify.accuracy = p.scene.planner.validation_tolerance;
    full = certify;
    certify.certify_only = true;
    double reach = 0.0;
    for (const Eigen::Vector3d& t : io::batchTargets(p.scene))
      reach = std::max(reach, (t - p.model.base().p_WB).norm());
    double ranges = 0.0;
    for (std::size_t i = 0; i < model.tubeCount(); ++i) {
      const kinematics::Tube& tube = model.tube(i);
      lo.push_back(tube.min_length);
      hi.push_back(std::isfinite(tube.max_length) ? tube.max_length
                                                  : tube.min_length + 2.0 * reach);
      ranges += hi.back() - lo.back();
    }
    length_scale = std::max(ranges / double(model.tubeCount()), 1e-9);
    radius = options.radius > 0.0 ? options.radius : 0.25 * ranges;
    if (options.samples == 0) {
      const int extra = std::max(0, static_cast<int>(model.tubeCount()) - 3);
      options.samples = std::size_t{1} << std::min(24, 20 + 2 * extra);
    }
    const auto started = Clock::now();
    tips.assign(3 * options.samples, 0.0f);
    const std::size_t chunk = 4096;
    const std::size_t chunks = (options.samples + chunk - 1) / chunk;
    parallelFor(chunks, threadCount(options.threads), [&](std::size_t c) {
      auto ws = model.makeWorkspace();
      kinematics::Backbone backbone;
      kinematics::Configuration q(model.dof());
      for (std::size_t s = c * chunk; s < std::min(options.samples, (c + 1) * chunk); ++s) {
        sample(s, q);
        model.backbone(q, *ws, backbone);
        for (int k = 0; k < 3; ++k) tips[3 * s + std::size_t(k)] = float(backbone.tip()[k]);
      }
    });
    setup_s = seconds(started);
  }

  void sample(std::size_t s, kinematics::Configuration& q) const {
    double u[32];
    halton.point(s, u);
    for (std::size_t i = 0; i < model.tubeCount(); ++i) {
      kinematics::length(q, i) = lo[i] + u[2 * i] * (hi[i] - lo[i]);
      kinematics::rotation(q, i) = kTwoPi * u[2 * i + 1];
    }
  }

  // Damped least squares onto the target, the cost descending in the
  // Jacobian's null space, validate() whenever the tip is within tolerance.
  bool refine(kinematics::Configuration& q, const Eigen::Vector3d& target,
              planner::CostFunction::Workspace& cws, kinematics::KinematicModel::Workspace& mws,
              Clock::time_point deadline, bool has_deadline) const {
    const Eigen::Index n = q.size();
    Eigen::VectorXd D(n), g(n), dx(n), gx(n);
    for (Eigen::Index i = 0; i < n; ++i) D[i] = i % 2 == 0 ? length_scale : 1.0;
    const double tol = certify.tolerance;
    const double lambda = 1e-2 * length_scale;
    double h = 0.02, prev_cost = std::numeric_limits<double>::infinity();
    double best_err = std::numeric_limits<double>::infinity();
    int stall = 0;
    Eigen::Vector3d tip;
    kinematics::PointJacobian J(3, n);
    for (int it = 0; it < options.iterations; ++it) {
      if (has_deadline && Clock::now() > deadline) return false;
      model.tipAndJacobian(q, length_scale, mws, tip, J);
      const Eigen::Vector3d e = target - tip;
      const double err = e.norm();
      if (!std::isfinite(err)) return false;
      const bool at_target = err <= 0.5 * tol;
      if (err <= tol && planner::validate(model, obstacles, q, target, certify).valid) return true;
      if (err < 0.99 * best_err) {
        best_err = err;
        stall = 0;
      } else if (!at_target && ++stall > 20) {
        return false;  // the tip no longer approaches the target
      }
      const double c = cost.evaluate(q, &g, cws);
      h = c > prev_cost ? 0.5 * h : std::min(1.25 * h, 0.1);
      if (at_target && h < 1e-4) return false;  // the cost settled without a valid plan
      prev_cost = c;
      const kinematics::PointJacobian Jx = J * D.asDiagonal();
      const Eigen::Matrix3d A = Jx * Jx.transpose() + lambda * lambda * Eigen::Matrix3d::Identity();
      const Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
      dx = Jx.transpose() * ldlt.solve(e);
      if (dx.norm() > 0.25) dx *= 0.25 / dx.norm();
      gx = D.asDiagonal() * g;
      gx -= Jx.transpose() * ldlt.solve(Jx * gx);
      const double gn = gx.norm();
      if (gn > 0.0 && std::isfinite(gn)) dx -= (h / gn) * gx;
      q += D.asDiagonal() * dx;
      for (std::size_t i = 0; i < model.tubeCount(); ++i) {
        double& l = kinematics::length(q, i);
        l = std::clamp(l, lo[i], hi[i]);
        double& r = kinematics::rotation(q, i);
        r = std::fmod(r, kTwoPi);
        if (r < 0.0) r += kTwoPi;
      }
    }
    model.tipAndJacobian(q, length_scale, mws, tip, J);
    return (target - tip).norm() <= tol &&
           planner::validate(model, obstacles, q, target, certify).valid;
  }

  WitnessResult find(const Eigen::Vector3d& target) const {
    const auto started = Clock::now();
    WitnessResult r;
    const bool has_deadline = options.time_limit > 0.0;
    const Clock::time_point deadline =
        started + std::chrono::duration_cast<Clock::duration>(
                      std::chrono::duration<double>(has_deadline ? options.time_limit : 0.0));
    // Candidates: the nearest sampled tips within the radius (ties by index).
    std::vector<std::pair<double, std::size_t>> near;
    const double r2 = radius * radius;
    double nearest2 = std::numeric_limits<double>::infinity();
    for (std::size_t s = 0; s < options.samples; ++s) {
      const double dx = tips[3 * s] - target.x(), dy = tips[3 * s + 1] - target.y(),
                   dz = tips[3 * s + 2] - target.z();
      const double d2 = dx * dx + dy * dy + dz * dz;
      nearest2 = std::min(nearest2, d2);
      if (d2 <= r2) near.emplace_back(d2, s);
    }
    r.nearest = std::sqrt(nearest2);
    if (near.size() > options.candidates) {
      std::nth_element(near.begin(), near.begin() + std::ptrdiff_t(options.candidates), near.end());
      near.resize(options.candidates);
    }
    r.candidates = near.size();
    char line[256];
    if (near.empty()) {
      r.verdict = WitnessVerdict::kNoSampleNear;
      std::snprintf(line, sizeof line,
                    "out of reach as far as known: no sampled tip within %.4g (nearest %.4g)",
                    radius, r.nearest);
      r.summary = line;
      r.time_s = seconds(started);
      return r;
    }
    // Lowest obstacle cost first: the most promising starting shapes.
    auto cws = cost.makeWorkspace();
    auto mws = model.makeWorkspace();
    kinematics::Configuration q(model.dof());
    std::vector<std::pair<double, std::size_t>> order;
    for (const auto& [d2, s] : near) {
      sample(s, q);
      const double c = cost.cost(q, cws);
      order.emplace_back(std::isfinite(c) ? c : std::numeric_limits<double>::max(), s);
    }
    std::sort(order.begin(), order.end());
    r.verdict = WitnessVerdict::kCandidatesExhausted;
    for (const auto& [c, s] : order) {
      if (has_deadline && Clock::now() > deadline) {
        r.verdict = WitnessVerdict::kBudget;
        break;
      }
      ++r.refined;
      sample(s, q);
      if (refine(q, target, cws, *mws, deadline, has_deadline)) {
        r.verdict = WitnessVerdict::kReachable;
        r.q = q;
        r.report = planner::validate(model, obstacles, q, target, full);
        break;
      }
    }
    if (r.verdict == WitnessVerdict::kReachable)
      std::snprintf(line, sizeof line,
                    "witness from candidate %zu of %zu (nearest sampled tip %.4g)", r.refined,
                    r.candidates, r.nearest);
    else if (r.verdict == WitnessVerdict::kBudget)
      std::snprintf(line, sizeof line,
                    "unknown: the %.4g s budget ran out after %zu of %zu candidates",
                    options.time_limit, r.refined, r.candidates);
    else
      std::snprintf(line, sizeof line,
                    "unreachable as far as known: %zu candidates refined, none valid", r.refined);
    r.summary = line;
    r.time_s = seconds(started);
    return r;
  }
};

Witness::Witness(const Problem& problem, WitnessOptions options)
    : impl_(std::make_unique<Impl>(problem, options)) {}
Witness::~Witness() = default;

WitnessResult Witness::find(const Eigen::Vector3d& target) const { return impl_->find(target); }

std::vector<WitnessResult> Witness::findAll(const std::vector<Eigen::Vector3d>& targets) const {
  std::vector<WitnessResult> out(targets.size());
  parallelFor(targets.size(), threadCount(impl_->options.threads),
              [&](std::size_t i) { out[i] = impl_->find(targets[i]); });
  return out;
}

std::size_t Witness::samples() const { return impl_->options.samples; }
double Witness::setupSeconds() const { return impl_->setup_s; }

}  // namespace cannula::evaluation
