#include "cannula/planner/tip_table.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <nanoflann.hpp>
#include <stdexcept>
#include <thread>

#include "cannula/core/math.h"

namespace cannula::planner {

namespace {

// Version 2: lengths over the whole of [min_length, max_length] (version 1
// stopped at 2 r); a version-1 entry has another key and is rebuilt.
constexpr char kMagic[8] = {'C', 'N', 'T', 'I', 'P', 'T', 'B', '2'};

std::uint64_t fnv(std::uint64_t h, const void* data, std::size_t size) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < size; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}
template <typename T>
std::uint64_t fnvValue(std::uint64_t h, const T& v) {
  return fnv(h, &v, sizeof v);
}
constexpr std::uint64_t kFnvBasis = 0xcbf29ce484222325ULL;

// splitmix64: a sample's coordinates from (seed, sample, coordinate) alone.
std::uint64_t mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
double uniform(std::uint64_t seed, std::uint64_t sample, std::uint64_t coordinate) {
  const std::uint64_t bits = mix(mix(seed ^ mix(sample)) ^ coordinate);
  return static_cast<double>(bits >> 11) * 0x1.0p-53;
}

double lengthHigh(const kinematics::Tube& tube, const TipTableOptions& options) {
  // The whole range, but no more than two full turns of a curved tube (more
  // only coils further) and, without a max_length, one turn, or twice the
  // straight initial range for a straight tube.
  const double turn = kTwoPi * tube.radiusOfCurvature();
  double high = tube.max_length;
  if (tube.curvature > 0.0)
    high = std::min(high, std::isfinite(high) ? 2.0 * turn : turn);
  else if (!std::isfinite(high))
    high = 2.0 * options.straight_length;
  return std::max(tube.min_length, high);
}

kinematics::Configuration sampleConfiguration(const kinematics::KinematicModel& model,
                                              const TipTableOptions& options, std::uint64_t k) {
  kinematics::Configuration q(static_cast<Eigen::Index>(model.dof()));
  for (std::size_t i = 0; i < model.tubeCount(); ++i) {
    const kinematics::Tube& tube = model.tube(i);
    const double lo = tube.min_length, hi = lengthHigh(tube, options);
    kinematics::length(q, i) = lo + (hi - lo) * uniform(options.seed, k, 2 * i);
    kinematics::rotation(q, i) = kTwoPi * uniform(options.seed, k, 2 * i + 1);
  }
  model.project(q);  // onto the model's linear constraints, if any
  return q;
}

Eigen::Vector3d toBase(const kinematics::BasePose& base, const Eigen::Vector3d& p_W) {
  return base.R_WB.transpose() * (p_W - base.p_WB);
}

}  // namespace

struct TipTable::Impl {
  // The k-d tree's view of the tips.
  struct Points {
    const std::vector<double>* tips = nullptr;
    std::size_t kdtree_get_point_count() const { return tips->size() / 3; }
    double kdtree_get_pt(std::size_t i, std::size_t d) const { return (*tips)[3 * i + d]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
      return false;
    }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Points>,
                                                   Points, 3, std::uint32_t>;

  std::uint64_t key = 0;
  std::size_t dof = 0;
  std::vector<double> q;     // samples x dof
  std::vector<double> tips;  // samples x 3, base frame
  Points points;
  std::unique_ptr<Tree> tree;

  void index() {
    points.tips = &tips;
    tree = std::make_unique<Tree>(3, points, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  }
};

TipTable::TipTable(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}

std::uint64_t TipTable::keyFor(const kinematics::KinematicModel& model,
                               const TipTableOptions& options) {
  std::uint64_t h = fnv(kFnvBasis, kMagic, sizeof kMagic);
  h = fnvValue(h, static_cast<std::uint64_t>(model.tubeCount()));
  for (std::size_t i = 0; i < model.tubeCount(); ++i) {
    const kinematics::Tube& t = model.tube(i);
    h = fnvValue(h, t.curvature);
    h = fnvValue(h, t.min_length);
    h = fnvValue(h, t.max_length);
    h = fnvValue(h, t.outer_diameter);
  }
  h = fnvValue(h, static_cast<std::int64_t>(options.samples));
  h = fnvValue(h, options.seed);
  h = fnvValue(h, options.straight_length);
  // A table of a model that can snap holds its stable samples only.
  if (model.reportsStability()) h = fnvValue(h, std::uint8_t{1});
  // The model by what it does: tips of probe configurations in the base
  // frame, rounded to floats so that rounding noise of another base pose
  // does not split one robot's tables (a rare split only costs a rebuild).
  TipTableOptions probe = options;
  probe.seed = 0x70726f6265ULL;
  for (std::uint64_t k = 0; k < 8; ++k) {
    const Eigen::Vector3d tip =
        toBase(model.base(), model.tip(sampleConfiguration(model, probe, k)));
    for (int a = 0; a < 3; ++a) h = fnvValue(h, static_cast<float>(tip[a]));
  }
  return h;
}

TipTable TipTable::build(const kinematics::KinematicModel& model, const TipTableOptions& options,
                         int threads) {
  if (options.samples < 0) throw std::invalid_argument("TipTable: negative sample count");
  auto impl = std::make_shared<Impl>();
  impl->key = keyFor(model, options);
  impl->dof = model.dof();
  const auto n = static_cast<std::size_t>(options.samples);
  impl->q.resize(n * impl->dof);
  impl->tips.resize(n * 3);
  const bool snaps = model.reportsStability();
  auto work = [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
      const kinematics::Configuration q = sampleConfiguration(model, options, k);
      Eigen::Vector3d tip_W;
      if (snaps) {
        // An elastically unstable sample is left out like an unsolved one.
        const kinematics::Backbone b = model.backbone(q);
        tip_W = b.stable().value_or(false) ? b.tip() : Eigen::Vector3d::Constant(std::nan(""));
      } else {
        tip_W = model.tip(q);
      }
      const Eigen::Vector3d tip = toBase(model.base(), tip_W);
      std::copy(q.data(), q.data() + q.size(), impl->q.begin() + static_cast<long>(k * impl->dof));
      for (int a = 0; a < 3; ++a) impl->tips[3 * k + static_cast<std::size_t>(a)] = tip[a];
    }
  };
  const std::size_t workers = std::max<std::size_t>(
      1, std::min<std::size_t>(static_cast<std::size_t>(std::max(threads, 1)), n / 1024 + 1));
  std::vector<std::thread> pool;
  for (std::size_t w = 1; w < workers; ++w)
    pool.emplace_back(work, n * w / workers, n * (w + 1) / workers);
  work(0, n / workers);
  for (std::thread& t : pool) t.join();
  // Samples the model could not solve (a NaN tip: a cosserat shooting that
  // did not converge) are left out, in order: no target is near them, the
  // k-d tree cannot order them, and the cache refuses non-finite numbers.
  // So are the unstable ones of a model that can snap: a seed there starts
  // the local solve where no plan is valid (unless the planner allows
  // unstable plans, whose random restarts still go there).
  std::size_t kept = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double* tip = impl->tips.data() + 3 * k;
    if (!(std::isfinite(tip[0]) && std::isfinite(tip[1]) && std::isfinite(tip[2]))) continue;
    if (kept != k) {
      std::copy(tip, tip + 3, impl->tips.begin() + static_cast<long>(3 * kept));
      std::copy(impl->q.begin() + static_cast<long>(k * impl->dof),
                impl->q.begin() + static_cast<long>((k + 1) * impl->dof),
                impl->q.begin() + static_cast<long>(kept * impl->dof));
    }
    ++kept;
  }
  impl->tips.resize(3 * kept);
  impl->q.resize(kept * impl->dof);
  impl->index();
  return TipTable(std::move(impl));
}

std::string TipTable::serialize() const {
  std::string out(kMagic, sizeof kMagic);
  auto put = [&out](const void* data, std::size_t size) {
    out.append(static_cast<const char*>(data), size);
  };
  const std::uint64_t n = size(), dof = impl_->dof;
  put(&impl_->key, 8);
  put(&n, 8);
  put(&dof, 8);
  if (n > 0) {  // an empty vector's data() may be null
    put(impl_->q.data(), impl_->q.size() * sizeof(double));
    put(impl_->tips.data(), impl_->tips.size() * sizeof(double));
  }
  const std::uint64_t check = fnv(kFnvBasis, out.data(), out.size());
  put(&check, 8);
  return out;
}

std::optional<TipTable> TipTable::deserialize(const std::string& bytes,
                                              std::uint64_t expected_key) {
  constexpr std::size_t kHeader = sizeof kMagic + 24;
  if (bytes.size() < kHeader + 8 || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    return std::nullopt;
  std::uint64_t key, n, dof, check;
  std::memcpy(&key, bytes.data() + 8, 8);
  std::memcpy(&n, bytes.data() + 16, 8);
  std::memcpy(&dof, bytes.data() + 24, 8);
  if (key != expected_key || dof == 0 || dof > 1024 || n > (std::uint64_t{1} << 32))
    return std::nullopt;
  const std::uint64_t doubles = n * (dof + 3);
  if (bytes.size() != kHeader + doubles * sizeof(double) + 8) return std::nullopt;
  std::memcpy(&check, bytes.data() + bytes.size() - 8, 8);
  if (check != fnv(kFnvBasis, bytes.data(), bytes.size() - 8)) return std::nullopt;
  auto impl = std::make_shared<Impl>();
  impl->key = key;
  impl->dof = static_cast<std::size_t>(dof);
  impl->q.resize(static_cast<std::size_t>(n * dof));
  impl->tips.resize(static_cast<std::size_t>(n * 3));
  if (n > 0) {  // an empty vector's data() may be null
    std::memcpy(impl->q.data(), bytes.data() + kHeader, impl->q.size() * sizeof(double));
    std::memcpy(impl->tips.data(), bytes.data() + kHeader + impl->q.size() * sizeof(double),
                impl->tips.size() * sizeof(double));
  }
  const auto finite = [](double v) { return std::isfinite(v); };
  if (!std::all_of(impl->q.begin(), impl->q.end(), finite) ||
      !std::all_of(impl->tips.begin(), impl->tips.end(), finite))
    return std::nullopt;
  impl->index();
  return TipTable(std::move(impl));
}

std::uint64_t TipTable::key() const { return impl_->key; }
std::size_t TipTable::size() const { return impl_->tips.size() / 3; }
std::size_t TipTable::dof() const { return impl_->dof; }

kinematics::Configuration TipTable::configuration(std::size_t i) const {
  if (i >= size()) throw std::out_of_range("TipTable::configuration: no such sample");
  return Eigen::Map<const Eigen::VectorXd>(impl_->q.data() + i * impl_->dof,
                                           static_cast<Eigen::Index>(impl_->dof));
}

Eigen::Vector3d TipTable::tip_B(std::size_t i) const {
  if (i >= size()) throw std::out_of_range("TipTable::tip_B: no such sample");
  return Eigen::Vector3d(impl_->tips[3 * i], impl_->tips[3 * i + 1], impl_->tips[3 * i + 2]);
}

void TipTable::nearest(const Eigen::Vector3d& p_B, std::size_t k,
                       std::vector<std::size_t>& out) const {
  out.clear();
  k = std::min(k, size());
  if (k == 0) return;
  std::vector<std::uint32_t> index(k);
  std::vector<double> d2(k);
  const double query[3] = {p_B.x(), p_B.y(), p_B.z()};
  const std::size_t found = impl_->tree->knnSearch(query, k, index.data(), d2.data());
  std::vector<std::pair<double, std::uint32_t>> hits;
  for (std::size_t i = 0; i < found; ++i) hits.emplace_back(d2[i], index[i]);
  std::sort(hits.begin(), hits.end());
  for (const auto& h : hits) out.push_back(h.second);
}

}  // namespace cannula::planner
