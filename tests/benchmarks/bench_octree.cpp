// Point-distance queries per second of OctoMap obstacles, at the resolutions
// a 20k- and a 200k-triangle mesh of the same organ stand for.
//
// The organ is a ball of radius 20 mm (a map in m, a scene in mm). A mesh of
// N triangles over its surface area A has triangles of area A/N; a voxel map
// with as many surface cells has resolution sqrt(A/N): 0.50 mm for 20k
// triangles, 0.16 mm for 200k. The .bt file is written directly (cubes inside
// the ball occupied, cubes outside unknown, finest cells touching it occupied), so
// the interior is stored as coarse cubes, as a pruned map would hold it.
//
//   cmake --build BUILD --target bench_geometry && BUILD/tests/bench_geometry
//   --benchmark_filter=Octree
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "cannula/geometry/loader.h"
#include "cannula/geometry/octree_obstacle.h"
#include "cannula/geometry/sphere.h"
#include "test_util.h"

namespace {

using cannula::geometry::Obstacle;

constexpr double kRadiusM = 0.020;  // the organ, in the map's metres
const Eigen::Vector3d kCenterM(0.0123, -0.0071, 0.0042);

class BallWriter {
 public:
  BallWriter(double res) : res_(res) {}

  std::string bt() {
    data_.clear();
    nodes_ = 1;
    node(Eigen::Vector3d::Zero(), 32768 * res_, 0);
    std::ostringstream out;
    out << "# Octomap OcTree binary file\nid OcTree\nsize " << nodes_ << "\nres " << res_
        << "\ndata\n"
        << data_;
    return out.str();
  }

 private:
  enum Code : unsigned { kUnknown = 0, kOccupied = 2, kInner = 3 };  // bits: (1<<1) occupied

  Code classify(const Eigen::Vector3d& c, double half, unsigned depth) const {
    const Eigen::Vector3d off = (c - kCenterM).cwiseAbs();
    const double near = (off - Eigen::Vector3d::Constant(half)).cwiseMax(0.0).norm();
    const double far = (off + Eigen::Vector3d::Constant(half)).norm();
    if (near > kRadiusM) return kUnknown;
    if (far <= kRadiusM) return kOccupied;
    if (depth == 16) return kOccupied;  // a finest cell touching the ball
    return kInner;
  }

  void node(const Eigen::Vector3d& c, double half, unsigned depth) {
    unsigned bits = 0;
    Code codes[8];
    Eigen::Vector3d centres[8];
    for (unsigned i = 0; i < 8; ++i) {
      const double q = half / 2;
      centres[i] = c + Eigen::Vector3d((i & 1) ? q : -q, (i & 2) ? q : -q, (i & 4) ? q : -q);
      codes[i] = classify(centres[i], q, depth + 1);
      // .bt: bit 2i set = free or inner, bit 2i+1 set = occupied or inner.
      if (codes[i] == kOccupied) bits |= 2u << (2 * i);
      if (codes[i] == kInner) bits |= 3u << (2 * i);
      if (codes[i] != kUnknown) ++nodes_;
    }
    data_.push_back(static_cast<char>(bits & 0xff));
    data_.push_back(static_cast<char>(bits >> 8));
    for (unsigned i = 0; i < 8; ++i)
      if (codes[i] == kInner) node(centres[i], half / 2, depth + 1);
  }

  double res_;
  std::string data_;
  unsigned long long nodes_ = 0;
};

struct Loaded {
  std::shared_ptr<const Obstacle> obstacle;
  std::size_t leaves = 0;
};

// One map per resolution, loaded once (scene in mm, file in m).
const Loaded& octree(double res_m) {
  static std::map<double, Loaded> cache;
  auto it = cache.find(res_m);
  if (it != cache.end()) return it->second;
  static cannula::test::TempDir dir;
  const std::string path =
      dir.write("ball-" + std::to_string(res_m) + ".bt", BallWriter(res_m).bt());
  cannula::geometry::ObstacleSpec spec;
  spec.kind = cannula::geometry::ObstacleKind::kOctomap;
  spec.source = cannula::geometry::FileSource{};
  spec.name = "organ";
  spec.scene_file = "bench.json";
  spec.key = "obstacles[0]";
  spec.file()->path = path;
  spec.file()->scale = 1000.0;
  Loaded loaded;
  loaded.obstacle = cannula::geometry::loadObstacle(spec);
  loaded.leaves =
      dynamic_cast<const cannula::geometry::OctreeObstacle&>(*loaded.obstacle).occupiedLeafCount();
  return cache.emplace(res_m, loaded).first->second;
}

// Query points in mm: 0 outside (2..20 mm from the surface), 1 near (within
// 2 mm of it), 2 inside (more than 2 mm deep).
std::vector<Eigen::Vector3d> points(int band) {
  const double r = 1000 * kRadiusM;
  const double lo[] = {r + 2, r - 2, 0}, hi[] = {r + 20, r + 2, r - 2};
  std::mt19937_64 rng(42 + band);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(lo[band], hi[band]);
  std::vector<Eigen::Vector3d> p;
  for (int i = 0; i < 4096; ++i)
    p.push_back(1000 * kCenterM + u(rng) * Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized());
  return p;
}

const char* kBandName[] = {"outside", "near", "inside"};

void run(benchmark::State& state, const Obstacle& obstacle, bool full) {
  const std::vector<Eigen::Vector3d> p = points(static_cast<int>(state.range(1)));
  std::size_t i = 0;
  for (auto _ : state) {
    if (full)
      benchmark::DoNotOptimize(obstacle.distance(p[i]));
    else
      benchmark::DoNotOptimize(obstacle.signedDistance(p[i]));
    i = (i + 1) % p.size();
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(kBandName[state.range(1)]);
}

// range(0): resolution in micrometres; range(1): the point band.
void BM_OctreeSignedDistance(benchmark::State& state) {
  const Loaded& map = octree(state.range(0) * 1e-6);
  state.counters["occupied_leaves"] = static_cast<double>(map.leaves);
  run(state, *map.obstacle, false);
}

void BM_OctreeDistanceWithNearest(benchmark::State& state) {
  run(state, *octree(state.range(0) * 1e-6).obstacle, true);
}

void BM_SphereSignedDistanceBaseline(benchmark::State& state) {
  const cannula::geometry::Sphere sphere(1000 * kCenterM, 1000 * kRadiusM);
  run(state, sphere, false);
}

void resolutions(benchmark::internal::Benchmark* b) {
  for (long res_um : {500, 160})
    for (long band : {0, 1, 2}) b->Args({res_um, band});
}

BENCHMARK(BM_OctreeSignedDistance)->Apply(resolutions);
BENCHMARK(BM_OctreeDistanceWithNearest)->Apply(resolutions);
BENCHMARK(BM_SphereSignedDistanceBaseline)->Args({0, 0})->Args({0, 1})->Args({0, 2});

}  // namespace

BENCHMARK_MAIN();
