#include "cannula/geometry/distance_field.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "cannula/core/disk_cache.h"
#include "cannula/core/error.h"
#include "cannula/core/files.h"
#include "cannula/geometry/complement_obstacle.h"
#include "cannula/geometry/labelmap_obstacle.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/octree_obstacle.h"
#include "field_grid.h"
#include "file_check.h"
#include "triangle_field.h"
#include "voxel_field.h"

namespace cannula::geometry {

namespace {

using Vec3 = Eigen::Vector3d;

// Cache file layout, this machine's byte order: magic, key, nodes (3 x
// int32), origin (3 x double), cell (double), then the float values, x
// fastest.
constexpr char kMagic[8] = {'C', 'N', 'L', 'S', 'D', 'F', '1', '\n'};
constexpr std::size_t kHeader = 8 + 8 + 3 * 4 + 3 * 8 + 8;

using detail::Grid;
using detail::workerCount;

// Largest coordinate a field's grid may reach: its float values hold
// distances of that order.
constexpr double kMaxFieldCoordinate = 1e30;
// Most nodes along one axis (what load() accepts).
constexpr double kMaxAxisNodes = double(1 << 20);

// Computed in double and checked before any cast to int: extents, cells and
// node counts from an obstacle's bounds can be anything a file holds.
Grid layout(const Aabb& box, const DistanceFieldOptions& o) {
  if (!(o.cell > 0.0) || !std::isfinite(o.cell))
    throw std::invalid_argument("distance field cell must be positive");
  if (!(o.margin > 0.0) || !std::isfinite(o.margin))
    throw std::invalid_argument("distance field margin must be positive");
  const Vec3 lo = box.min - Vec3::Constant(o.margin);
  const Vec3 hi = box.max + Vec3::Constant(o.margin);
  const Vec3 extent = hi - lo;
  if (!lo.allFinite() || !hi.allFinite() || !extent.allFinite() || !(extent.array() > 0.0).all() ||
      lo.cwiseAbs().maxCoeff() > kMaxFieldCoordinate ||
      hi.cwiseAbs().maxCoeff() > kMaxFieldCoordinate)
    throw std::invalid_argument(
        "distance field of an obstacle whose bounds are not finite numbers "
        "within 1e30");
  Grid g;
  g.origin = lo;
  // A cell wider than the whole box adds nothing but nodes far from it.
  g.cell = std::min(o.cell, extent.maxCoeff());
  const double max_nodes = static_cast<double>(std::max<std::size_t>(o.max_nodes, 8));
  double n[3];
  for (;;) {
    double total = 1.0, longest = 0.0;
    for (int a = 0; a < 3; ++a) {
      n[a] = std::max(2.0, std::ceil(extent[a] / g.cell) + 1.0);
      total *= n[a];
      longest = std::max(longest, n[a]);
    }
    if (total <= max_nodes && longest <= kMaxAxisNodes) break;
    if (!std::isfinite(total)) {  // a tiny cell in a vast box: start from a fitting one
      g.cell = std::max(2.0 * g.cell, extent.maxCoeff() / std::cbrt(max_nodes));
      continue;
    }
    g.cell *= std::max({1.001, std::cbrt(total / max_nodes), longest / kMaxAxisNodes});
  }
  for (int a = 0; a < 3; ++a) g.n[a] = static_cast<int>(n[a]);
  return g;
}

// The cell holding u (grid units) along an axis of n >= 2 nodes, clamped
// into the grid; a NaN counts as the grid's first node (the caller answers
// NaN for a point that is not finite).
double clampedIndex(double u, int n, int* i) {
  const double top = static_cast<double>(n - 1);
  if (!(u > 0.0)) u = 0.0;
  if (u > top) u = top;
  *i = std::min(static_cast<int>(u), n - 2);
  return u - *i;
}

// "sampled": see the class comment.
class SampledBuild {
 public:
  SampledBuild(const Obstacle& source, const Grid& g, std::size_t max_samples, unsigned workers)
      : source_(source), g_(g), max_samples_(max_samples), workers_(workers) {
    for (int a = 0; a < 3; ++a) blocks_[a] = (g.n[a] - 1 + kBlock - 1) / kBlock;
  }

  // Phases 1 and 2: the corner lattice and each block's verdict.
  void judge() {
    const std::size_t lx = static_cast<std::size_t>(blocks_[0]) + 1,
                      ly = static_cast<std::size_t>(blocks_[1]) + 1;
    const std::size_t block_count = static_cast<std::size_t>(blocks_[0]) * blocks_[1] * blocks_[2];
    // 1. The corner lattice, exact, in an array of its own: written here,
    // only read afterwards (blocks on other threads share these corners).
    lattice_.assign(lx * ly * (static_cast<std::size_t>(blocks_[2]) + 1), 0.0);
    parallel(blocks_[2] + 1, [&](int z_begin, int z_end, std::size_t* taken) {
      for (int bz = z_begin; bz < z_end; ++bz)
        for (int by = 0; by <= blocks_[1]; ++by)
          for (int bx = 0; bx <= blocks_[0]; ++bx) {
            lattice_[latticeIndex(bx, by, bz)] =
                source_.signedDistance(g_.point(corner(bx, 0), corner(by, 1), corner(bz, 2)));
            ++*taken;
          }
    });
    // 2. Each block's verdict from its corners and (sampled) centre.
    centres_.assign(block_count, 0.0);
    has_centre_.assign(block_count, 0);
    refine_.assign(block_count, 0);
    parallel(blocks_[2], [&](int z_begin, int z_end, std::size_t* taken) {
      for (int bz = z_begin; bz < z_end; ++bz)
        for (int by = 0; by < blocks_[1]; ++by)
          for (int bx = 0; bx < blocks_[0]; ++bx) {
            Block b = block(bx, by, bz);
            double c[8];
            for (int q = 0; q < 8; ++q)
              c[q] = lattice_[latticeIndex(bx + (q & 1), by + ((q >> 1) & 1), bz + ((q >> 2) & 1))];
            const std::size_t id = blockIndex(bx, by, bz);
            if (b.e[0] <= 1 && b.e[1] <= 1 && b.e[2] <= 1) continue;  // corners only
            if (!far(c, b.e)) {
              refine_[id] = 1;
              continue;
            }
            has_centre_[id] = 1;
            centres_[id] = source_.signedDistance(
                0.5 * (g_.point(b.o[0], b.o[1], b.o[2]) +
                       g_.point(b.o[0] + b.e[0], b.o[1] + b.e[1], b.o[2] + b.e[2])));
            ++*taken;
            refine_[id] = !predicted(c, centres_[id]);
          }
    });
    // Whatever the budget leaves goes in equal shares to the blocks that
    // need refining, so the result does not depend on the threads.
    refining_ =
        static_cast<std::size_t>(std::count(refine_.begin(), refine_.end(), std::uint8_t{1}));
    share_ = refining_ > 0 && max_samples_ > taken_ ? (max_samples_ - taken_) / refining_ : 0;
  }

  // Whether refining every block that asks for it is expected to fit the
  // budget (at kExpected samples each), or the grid cannot be coarser.
  bool fits() const {
    const double remaining = max_samples_ > taken_ ? double(max_samples_ - taken_) : 0.0;
    return double(refining_) * kExpected <= remaining ||
           static_cast<std::size_t>(blocks_[0]) * blocks_[1] * blocks_[2] <= 1;
  }
  // How much coarser a cell should be to fit: the samples near a surface go
  // with its area in cells, i.e. 1 / cell^2.
  double coarsening() const {
    const double remaining = max_samples_ > taken_ ? double(max_samples_ - taken_) : 1.0;
    return std::clamp(std::sqrt(double(refining_) * kExpected / remaining), 1.1, 4.0);
  }
  std::size_t taken() const { return taken_; }

  // Phase 3: every block filled.
  std::vector<float> finish() {
    // 3. Every block on its own, writing only the nodes it owns.
    values_.assign(g_.count(), 0.0f);
    parallel(blocks_[2],
             [&](int z_begin, int z_end, std::size_t* taken) { fill(z_begin, z_end, taken); });
    return std::move(values_);
  }

 private:
  static constexpr int kBlock = 8;  // cells; refined by halving down to single cells
  static constexpr int kSide = kBlock + 1;
  // Samples a block that needs refining typically takes (measured 350 to
  // 480 on octree maps; at most about 800).
  static constexpr double kExpected = 400.0;

  struct Block {
    int o[3];  // first node
    int e[3];  // extents in cells, 1..kBlock
  };
  struct Box {
    int lo[3], hi[3];  // block-local nodes
    double nearest;    // smallest |corner value|: boxes nearest the surface are refined first
  };

  int corner(int b, int a) const { return std::min(b * kBlock, g_.n[a] - 1); }
  Block block(int bx, int by, int bz) const {
    Block b{{corner(bx, 0), corner(by, 1), corner(bz, 2)}, {0, 0, 0}};
    b.e[0] = corner(bx + 1, 0) - b.o[0];
    b.e[1] = corner(by + 1, 1) - b.o[1];
    b.e[2] = corner(bz + 1, 2) - b.o[2];
    return b;
  }
  std::size_t latticeIndex(int bx, int by, int bz) const {
    const std::size_t lx = static_cast<std::size_t>(blocks_[0]) + 1,
                      ly = static_cast<std::size_t>(blocks_[1]) + 1;
    return (static_cast<std::size_t>(bz) * ly + static_cast<std::size_t>(by)) * lx +
           static_cast<std::size_t>(bx);
  }
  std::size_t blockIndex(int bx, int by, int bz) const {
    return (static_cast<std::size_t>(bz) * static_cast<std::size_t>(blocks_[1]) +
            static_cast<std::size_t>(by)) *
               static_cast<std::size_t>(blocks_[0]) +
           static_cast<std::size_t>(bx);
  }
  static std::size_t localIndex(int i, int j, int k) {
    return static_cast<std::size_t>((k * kSide + j) * kSide + i);
  }

  // No surface crosses a box whose corners are all farther from it than half
  // the box's diagonal (each point of the box is that close to a corner),
  // and every node of it is then more than sqrt(3) cells from the surface
  // when the corners are that much farther still.
  bool far(const double* c, const int* e) const {
    double smallest = std::numeric_limits<double>::infinity();
    for (int q = 0; q < 8; ++q) smallest = std::min(smallest, std::abs(c[q]));
    const double half_diagonal = 0.5 * std::sqrt(double(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]));
    return smallest > g_.cell * (half_diagonal + std::sqrt(3.0));
  }
  // The centre is predicted by the corners' mean to 0.05 cells.
  bool predicted(const double* c, double centre) const {
    double mean = 0.0;
    for (int q = 0; q < 8; ++q) mean += 0.125 * c[q];
    return std::abs(centre - mean) <= 0.05 * g_.cell;
  }

  template <class Job>
  void parallel(int layers, Job&& job) {
    const int workers =
        static_cast<int>(std::min<unsigned>(workers_, static_cast<unsigned>(std::max(layers, 1))));
    std::vector<std::size_t> taken(static_cast<std::size_t>(workers), 0);
    std::vector<std::thread> pool;
    for (int w = 0; w < workers; ++w)
      pool.emplace_back([&, w] {
        job(layers * w / workers, layers * (w + 1) / workers, &taken[static_cast<std::size_t>(w)]);
      });
    for (std::thread& t : pool) t.join();
    for (std::size_t t : taken) taken_ += t;
  }

  // A box whose eight corners are known is interpolated when it passes far()
  // and predicted() (its centre sampled), else split in halves with exact
  // values at the new corners, down to single cells. Level by level, nearest
  // the surface first, while the block's share of samples lasts; a box the
  // share cannot split is interpolated.
  void fill(int z_begin, int z_end, std::size_t* taken) {
    std::vector<double> local(kSide * kSide * kSide);
    std::vector<std::uint8_t> exact(local.size());
    std::vector<Box> level, next, leaves;
    for (int bz = z_begin; bz < z_end; ++bz)
      for (int by = 0; by < blocks_[1]; ++by)
        for (int bx = 0; bx < blocks_[0]; ++bx) {
          const Block b = block(bx, by, bz);
          const std::size_t id = blockIndex(bx, by, bz);
          std::fill(exact.begin(), exact.end(), 0);
          for (int q = 0; q < 8; ++q) {
            const int i = q & 1 ? b.e[0] : 0, j = q & 2 ? b.e[1] : 0, k = q & 4 ? b.e[2] : 0;
            local[localIndex(i, j, k)] =
                lattice_[latticeIndex(bx + (q & 1), by + ((q >> 1) & 1), bz + ((q >> 2) & 1))];
            exact[localIndex(i, j, k)] = 1;
          }
          if (has_centre_[id] && b.e[0] % 2 == 0 && b.e[1] % 2 == 0 && b.e[2] % 2 == 0) {
            local[localIndex(b.e[0] / 2, b.e[1] / 2, b.e[2] / 2)] = centres_[id];
            exact[localIndex(b.e[0] / 2, b.e[1] / 2, b.e[2] / 2)] = 1;
          }
          std::size_t budget = refine_[id] ? share_ : 0;
          auto sample = [&](int i, int j, int k) {
            local[localIndex(i, j, k)] =
                source_.signedDistance(g_.point(b.o[0] + i, b.o[1] + j, b.o[2] + k));
            exact[localIndex(i, j, k)] = 1;
            ++*taken;
          };
          auto cornerValues = [&](const Box& box, double* c) {
            double nearest = std::numeric_limits<double>::infinity();
            for (int q = 0; q < 8; ++q) {
              c[q] = local[localIndex(q & 1 ? box.hi[0] : box.lo[0], q & 2 ? box.hi[1] : box.lo[1],
                                      q & 4 ? box.hi[2] : box.lo[2])];
              nearest = std::min(nearest, std::abs(c[q]));
            }
            return nearest;
          };
          leaves.clear();
          level.assign(1, Box{{0, 0, 0}, {b.e[0], b.e[1], b.e[2]}, 0.0});
          bool judged = true;  // the whole block's verdict is refine_[id]
          while (!level.empty()) {
            std::stable_sort(level.begin(), level.end(),
                             [](const Box& x, const Box& y) { return x.nearest < y.nearest; });
            next.clear();
            for (const Box& box : level) {
              const int e[3] = {box.hi[0] - box.lo[0], box.hi[1] - box.lo[1],
                                box.hi[2] - box.lo[2]};
              if (e[0] <= 1 && e[1] <= 1 && e[2] <= 1) continue;  // corners only, all exact
              double c[8];
              cornerValues(box, c);
              bool split;
              if (judged) {
                split = refine_[id] != 0;
              } else if (!far(c, e)) {
                split = true;
              } else if (budget == 0) {
                split = false;  // no sample left for the centre: interpolated
              } else {
                --budget;
                const bool node = e[0] % 2 == 0 && e[1] % 2 == 0 && e[2] % 2 == 0;
                double centre;
                if (node) {
                  const int ci = (box.lo[0] + box.hi[0]) / 2, cj = (box.lo[1] + box.hi[1]) / 2,
                            ck = (box.lo[2] + box.hi[2]) / 2;
                  sample(ci, cj, ck);  // kept: the split below would sample it again
                  centre = local[localIndex(ci, cj, ck)];
                } else {
                  centre = source_.signedDistance(
                      0.5 * (g_.point(b.o[0] + box.lo[0], b.o[1] + box.lo[1], b.o[2] + box.lo[2]) +
                             g_.point(b.o[0] + box.hi[0], b.o[1] + box.hi[1], b.o[2] + box.hi[2])));
                  ++*taken;
                }
                split = !predicted(c, centre);
              }
              if (!split) {
                leaves.push_back(box);
                continue;
              }
              // Split every axis longer than one cell; exact values at the new corners.
              int cut[3][3];
              for (int a = 0; a < 3; ++a) {
                cut[a][0] = box.lo[a];
                cut[a][1] = e[a] > 1 ? (box.lo[a] + box.hi[a]) / 2 : box.hi[a];
                cut[a][2] = box.hi[a];
              }
              std::size_t cost = 0;
              for (int kk : cut[2])
                for (int jj : cut[1])
                  for (int ii : cut[0]) cost += exact[localIndex(ii, jj, kk)] ? 0 : 1;
              if (cost > budget) {  // counts repeated points more than once: conservative
                leaves.push_back(box);
                continue;
              }
              for (int kk : cut[2])
                for (int jj : cut[1])
                  for (int ii : cut[0])
                    if (!exact[localIndex(ii, jj, kk)]) {
                      sample(ii, jj, kk);
                      --budget;
                    }
              for (int z = 0; z < 2; ++z)
                for (int y = 0; y < 2; ++y)
                  for (int x = 0; x < 2; ++x) {
                    if (cut[0][x] == cut[0][x + 1] || cut[1][y] == cut[1][y + 1] ||
                        cut[2][z] == cut[2][z + 1])
                      continue;
                    Box child{{cut[0][x], cut[1][y], cut[2][z]},
                              {cut[0][x + 1], cut[1][y + 1], cut[2][z + 1]},
                              0.0};
                    double cc[8];
                    child.nearest = cornerValues(child, cc);
                    next.push_back(child);
                  }
            }
            judged = false;
            std::swap(level, next);
          }
          // Interpolated boxes, coarse before fine (a finer box's values win
          // on the faces they share), fill the nodes not sampled.
          for (const Box& box : leaves) {
            double c[8];
            cornerValues(box, c);
            const int e[3] = {box.hi[0] - box.lo[0], box.hi[1] - box.lo[1], box.hi[2] - box.lo[2]};
            for (int k = box.lo[2]; k <= box.hi[2]; ++k)
              for (int j = box.lo[1]; j <= box.hi[1]; ++j)
                for (int i = box.lo[0]; i <= box.hi[0]; ++i) {
                  if (exact[localIndex(i, j, k)]) continue;
                  const double x = double(i - box.lo[0]) / std::max(1, e[0]),
                               y = double(j - box.lo[1]) / std::max(1, e[1]),
                               z = double(k - box.lo[2]) / std::max(1, e[2]);
                  double v = 0.0;
                  for (int q = 0; q < 8; ++q)
                    v += c[q] * (q & 1 ? x : 1 - x) * (q & 2 ? y : 1 - y) * (q & 4 ? z : 1 - z);
                  local[localIndex(i, j, k)] = v;
                }
          }
          // The block owns its half-open box, and the grid's last layers.
          const int ie = bx + 1 == blocks_[0] ? b.e[0] : b.e[0] - 1,
                    je = by + 1 == blocks_[1] ? b.e[1] : b.e[1] - 1,
                    ke = bz + 1 == blocks_[2] ? b.e[2] : b.e[2] - 1;
          for (int k = 0; k <= ke; ++k)
            for (int j = 0; j <= je; ++j)
              for (int i = 0; i <= ie; ++i)
                values_[g_.index(b.o[0] + i, b.o[1] + j, b.o[2] + k)] =
                    static_cast<float>(local[localIndex(i, j, k)]);
        }
  }

  const Obstacle& source_;
  const Grid& g_;
  const std::size_t max_samples_;
  const unsigned workers_;
  std::array<int, 3> blocks_{};
  std::vector<double> lattice_;  // block corners, exact
  std::vector<double> centres_;  // block centres where sampled
  std::vector<std::uint8_t> has_centre_;
  std::vector<std::uint8_t> refine_;  // per block: its corners and centre call for refining
  std::size_t refining_ = 0;          // blocks that call for refining
  std::size_t share_ = 0;             // samples each refining block may take
  std::size_t taken_ = 0;             // samples taken so far
  std::vector<float> values_;
};

std::uint64_t fnv(std::uint64_t h, const void* data, std::size_t size) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < size; ++i) h = (h ^ bytes[i]) * 1099511628211ull;
  return h;
}

template <class T>
std::uint64_t fnvValue(std::uint64_t h, const T& value) {
  return fnv(h, &value, sizeof value);
}

std::string hex(std::uint64_t v) {
  std::ostringstream s;
  s << std::hex;
  s.width(16);
  s.fill('0');
  s << v;
  return s.str();
}

}  // namespace

std::shared_ptr<const DistanceField> DistanceField::build(const Obstacle& source,
                                                          const DistanceFieldOptions& options,
                                                          DistanceFieldInfo* info) {
  const auto started = std::chrono::steady_clock::now();
  Grid g = layout(source.bounds(), options);
  std::shared_ptr<DistanceField> field(new DistanceField());
  const auto* mesh = dynamic_cast<const MeshObstacle*>(&source);
  std::size_t samples = 0;
  FieldMethod method = FieldMethod::kSampled;
  const auto* labels = dynamic_cast<const LabelmapObstacle*>(&source);
  std::optional<detail::VoxelField> voxels;
  if (const auto* octree = dynamic_cast<const OctreeObstacle*>(&source)) {
    if (const std::optional<OctreeObstacle::Lattice> lattice = octree->alignedLattice())
      voxels = detail::buildFromVoxels(*lattice, options, workerCount(options.threads));
  } else if (labels != nullptr) {
    if (const std::optional<OctreeObstacle::Lattice> lattice = labels->alignedLattice())
      voxels = detail::buildFromVoxels(*lattice, options, workerCount(options.threads));
  }
  if (mesh != nullptr) {
    field->values_ = detail::buildFromTriangles(*mesh, g, workerCount(options.threads));
    method = FieldMethod::kTriangles;
  } else if (voxels) {
    g = voxels->grid;
    field->values_ = std::move(voxels->values);
    method = FieldMethod::kVoxels;
  } else if (labels != nullptr) {
    // Any other label map (oblique, anisotropic, a lattice beyond
    // max_nodes): its boundary faces' triangles, signed by its voxels.
    field->values_ = detail::buildFromTriangles(*labels, g, workerCount(options.threads));
    method = FieldMethod::kTriangles;
  } else {
    // A coarser grid refined fully is far more accurate than a fine one the
    // budget cuts short, so the cell grows until the refinement is expected
    // to fit; each try costs only its corners and block centres. The shares
    // keep the budget even when the expectation is exceeded.
    for (int attempt = 0;; ++attempt) {
      SampledBuild sampled(source, g, options.max_samples, workerCount(options.threads));
      sampled.judge();
      if (sampled.fits() || attempt == 16) {
        field->values_ = sampled.finish();
        samples += sampled.taken();
        break;
      }
      samples += sampled.taken();
      DistanceFieldOptions coarser = options;
      coarser.cell = g.cell * sampled.coarsening();
      g = layout(source.bounds(), coarser);
    }
  }
  field->origin_ = g.origin;
  field->cell_ = g.cell;
  field->n_ = g.n;
  field->bounds_ = source.bounds();
  field->kind_ = source.kind();
  field->setName(source.name());
  if (info != nullptr) {
    info->obstacle = source.name();
    info->nodes = g.n;
    info->cell = g.cell;
    info->bytes = field->values_.size() * sizeof(float);
    info->from_cache = false;
    info->method = method;
    info->samples = samples;
    info->seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  }
  return field;
}

std::string DistanceField::encode(std::uint64_t key) const {
  std::string out(kHeader + values_.size() * sizeof(float), '\0');
  char* w = out.data();
  auto put = [&](const void* p, std::size_t size) {
    std::memcpy(w, p, size);
    w += size;
  };
  put(kMagic, sizeof kMagic);
  put(&key, sizeof key);
  for (int a = 0; a < 3; ++a) {
    const std::int32_t n = n_[static_cast<std::size_t>(a)];
    put(&n, sizeof n);
  }
  put(origin_.data(), 3 * sizeof(double));
  put(&cell_, sizeof cell_);
  put(values_.data(), values_.size() * sizeof(float));
  return out;
}

void DistanceField::save(const std::string& path, std::uint64_t key) const {
  writeFileAtomically(path, encode(key));
}

std::shared_ptr<const DistanceField> DistanceField::load(const std::string& path, std::uint64_t key,
                                                         const Obstacle& source) {
  // A cache entry that is missing, not a regular file (a FIFO would block)
  // or unreadable is rebuilt, never waited on.
  std::uint64_t size = 0;
  if (!detail::unreadableReason(path, size).empty()) return nullptr;
  std::string data;
  try {
    data = detail::readRegularFile(path);
  } catch (const InputError&) {
    return nullptr;
  }
  return decode(data, key, source);
}

std::shared_ptr<const DistanceField> DistanceField::decode(const std::string& data,
                                                           std::uint64_t key,
                                                           const Obstacle& source) {
  if (data.size() < kHeader || std::memcmp(data.data(), kMagic, sizeof kMagic) != 0) return nullptr;
  const char* r = data.data() + sizeof kMagic;
  auto get = [&](void* p, std::size_t size) {
    std::memcpy(p, r, size);
    r += size;
  };
  std::uint64_t stored = 0;
  get(&stored, sizeof stored);
  if (stored != key) return nullptr;
  std::shared_ptr<DistanceField> field(new DistanceField());
  std::size_t count = 1;
  for (int a = 0; a < 3; ++a) {
    std::int32_t n = 0;
    get(&n, sizeof n);
    if (n < 2 || n > (1 << 20)) return nullptr;
    field->n_[static_cast<std::size_t>(a)] = n;
    count *= static_cast<std::size_t>(n);
  }
  get(field->origin_.data(), 3 * sizeof(double));
  get(&field->cell_, sizeof field->cell_);
  if (!(field->cell_ > 0.0) || !field->origin_.allFinite()) return nullptr;
  if (data.size() != kHeader + count * sizeof(float)) return nullptr;
  field->values_.resize(count);
  get(field->values_.data(), count * sizeof(float));
  for (float v : field->values_)
    if (!std::isfinite(v)) return nullptr;
  field->bounds_ = source.bounds();
  field->kind_ = source.kind();
  field->setName(source.name());
  return field;
}

double DistanceField::interpolate(const Eigen::Vector3d& p, Eigen::Vector3d* gradient) const {
  if (!p.allFinite()) {  // no grid index for it: an answer that fails validation, not a node
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (gradient != nullptr) *gradient = Vec3::Constant(nan);
    return nan;
  }
  const Vec3 u = (p - origin_) / cell_;
  int i[3];
  double f[3];
  Vec3 outside = Vec3::Zero();  // from the nearest grid point to p
  for (int a = 0; a < 3; ++a) {
    f[a] = clampedIndex(u[a], n_[static_cast<std::size_t>(a)], &i[a]);
    const double top = static_cast<double>(n_[static_cast<std::size_t>(a)] - 1);
    if (u[a] < 0.0) outside[a] = u[a] * cell_;
    if (u[a] > top) outside[a] = (u[a] - top) * cell_;
  }
  double c[8];
  for (int q = 0; q < 8; ++q)
    c[q] = node(i[0] + (q & 1), i[1] + ((q >> 1) & 1), i[2] + ((q >> 2) & 1));
  const double x = f[0], y = f[1], z = f[2];
  const double c00 = c[0] + x * (c[1] - c[0]), c10 = c[2] + x * (c[3] - c[2]);
  const double c01 = c[4] + x * (c[5] - c[4]), c11 = c[6] + x * (c[7] - c[6]);
  const double c0 = c00 + y * (c10 - c00), c1 = c01 + y * (c11 - c01);
  double value = c0 + z * (c1 - c0);
  const double away = outside.norm();
  if (gradient != nullptr) {
    const double dx0 = (c[1] - c[0]) + y * ((c[3] - c[2]) - (c[1] - c[0]));
    const double dx1 = (c[5] - c[4]) + y * ((c[7] - c[6]) - (c[5] - c[4]));
    Vec3 g((dx0 + z * (dx1 - dx0)), ((c10 - c00) + z * ((c11 - c01) - (c10 - c00))), c1 - c0);
    g /= cell_;
    for (int a = 0; a < 3; ++a)
      if (outside[a] != 0.0) g[a] = 0.0;  // clamped: the interpolant does not move
    if (away > 0.0) g += outside / away;
    *gradient = g;
  }
  return value + away;
}

double DistanceField::signedDistance(const Eigen::Vector3d& p_W) const {
  return interpolate(p_W, nullptr);
}

DistanceResult DistanceField::distance(const Eigen::Vector3d& p_W) const {
  return distance(p_W, DistanceRequest::full());
}

DistanceResult DistanceField::distance(const Eigen::Vector3d& p_W,
                                       const DistanceRequest& request) const {
  DistanceResult result;
  if (request.gradient) {
    result.distance = interpolate(p_W, &result.gradient_W);
    result.has_gradient = true;
  } else {
    result.distance = interpolate(p_W, nullptr);
  }
  return result;
}

std::uint64_t distanceFieldKey(const Obstacle& obstacle, const ObstacleSpec& spec,
                               const DistanceFieldOptions& options) {
  std::uint64_t h = 1469598103934665603ull;
  h = fnv(h, kMagic, sizeof kMagic);
  h = fnvValue(h, options.cell);
  h = fnvValue(h, options.margin);
  h = fnvValue(h, static_cast<std::uint64_t>(options.max_nodes));
  const std::string type = obstacle.type();
  h = fnv(h, type.data(), type.size());
  if (const auto* mesh = dynamic_cast<const MeshObstacle*>(&obstacle)) {
    h = fnvValue(h, static_cast<int>(mesh->sign()));  // the same triangles, signed or not
    // The build's version: 2 propagates from 26 neighbours (other values
    // than version 1's, whose entries are so rebuilt, not served).
    constexpr char kTrianglesVersion[] = "triangles-2";
    h = fnv(h, kTrianglesVersion, sizeof kTrianglesVersion);
    // The triangles by hashBytes: several times faster than FNV's byte
    // loop over a million triangles, on every warm start.
    const TriangleMesh tm = *mesh->boundaryMesh();
    h = hashBytes(tm.vertices.data(), tm.vertices.size() * sizeof(tm.vertices[0]), h);
    h = hashBytes(tm.triangles.data(), tm.triangles.size() * sizeof(tm.triangles[0]), h);
    return h;
  }
  const FileSource* file = spec.file();
  if (file == nullptr)
    throw std::invalid_argument("distanceFieldKey: " + spec.name + " is not read from a file");
  std::ifstream in(file->path, std::ios::binary);
  char buffer[1 << 16];
  while (in.read(buffer, sizeof buffer) || in.gcount() > 0)
    h = fnv(h, buffer, static_cast<std::size_t>(in.gcount()));
  h = fnvValue(h, file->scale);
  h = fnv(h, file->transform.data(), 16 * sizeof(double));
  // A sphere's centre and radius, zero for a file: still hashed, so that the
  // keys of fields cached by earlier versions stay the same.
  const Eigen::Vector3d no_center = Eigen::Vector3d::Zero();
  h = fnv(h, no_center.data(), 3 * sizeof(double));
  h = fnvValue(h, 0.0);
  h = fnvValue(h, static_cast<std::uint64_t>(options.max_samples));  // only sampled fields use it
  // Octomaps aligned with the scene's axes are built from their voxels
  // (another grid, exact values): not the sampled entries of earlier versions.
  if (const auto* octree = dynamic_cast<const OctreeObstacle*>(&obstacle))
    if (octree->alignedWithScene()) {
      constexpr char kVoxels[] = "voxels-1";
      h = fnv(h, kVoxels, sizeof kVoxels);
    }
  // A point cloud is its file's points with the balls' radius; "points-2":
  // the exact depth inside (fields of earlier versions sampled a shallower
  // value there).
  if (obstacle.kind() == ObstacleKind::kPoints) {
    constexpr char kPoints[] = "points-2";
    h = fnv(h, kPoints, sizeof kPoints);
    h = fnvValue(h, file->radius);
  }
  // A labelmap is its file's selected labels in its space: another
  // selection of the same file is another obstacle. Version 2: label maps
  // not aligned with the scene are built from their triangles (other values
  // and cell than version 1's sampled fields, which are so rebuilt, not
  // served).
  if (obstacle.kind() == ObstacleKind::kLabelmap) {
    constexpr char kLabelmap[] = "labelmap-2";
    h = fnv(h, kLabelmap, sizeof kLabelmap);
    h = fnvValue(h, static_cast<std::uint64_t>(file->ras));
    h = fnvValue(h, static_cast<std::uint64_t>(file->labels.size()));
    h = fnv(h, file->labels.data(), file->labels.size() * sizeof(std::int32_t));
    if (const auto* labels = dynamic_cast<const LabelmapObstacle*>(&obstacle))
      if (labels->alignedWithScene()) {
        constexpr char kVoxels[] = "voxels-1";
        h = fnv(h, kVoxels, sizeof kVoxels);
      }
  }
  return h;
}

namespace {

// The cached field of `obstacle`, or nullptr (a miss, or an entry that does
// not check out, which is removed). Fills `entry` on a hit.
std::shared_ptr<const DistanceField> readCachedField(const DiskCache& cache,
                                                     const std::string& key_hex, std::uint64_t key,
                                                     const Obstacle& obstacle,
                                                     DistanceFieldInfo& entry) {
  const auto started = std::chrono::steady_clock::now();
  const std::optional<std::string> bytes = cache.read(key_hex, kFieldCacheKind);
  if (!bytes) return nullptr;
  std::shared_ptr<const DistanceField> field = DistanceField::decode(*bytes, key, obstacle);
  if (field == nullptr) {
    cache.remove(key_hex, kFieldCacheKind);
    return nullptr;
  }
  entry.obstacle = obstacle.name();
  entry.nodes = field->nodes();
  entry.cell = field->cell();
  entry.bytes = static_cast<std::size_t>(field->nodes()[0]) * field->nodes()[1] *
                field->nodes()[2] * sizeof(float);
  entry.from_cache = true;
  entry.method = FieldMethod::kCache;
  entry.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return field;
}

}  // namespace

ObstacleSet withDistanceFields(const ObstacleSet& exact, const std::vector<ObstacleSpec>& specs,
                               const DistanceFieldOptions& options, const std::string& cache_dir,
                               std::vector<DistanceFieldInfo>* info) {
  const DiskCache cache(cache_dir);
  return withDistanceFields(exact, specs, options, cache, info);
}

ObstacleSet withDistanceFields(const ObstacleSet& exact, const std::vector<ObstacleSpec>& specs,
                               const DistanceFieldOptions& options, const DiskCache& cache,
                               std::vector<DistanceFieldInfo>* info,
                               const FieldProgress& progress) {
  std::vector<std::shared_ptr<const Obstacle>> out(exact.obstacles().begin(),
                                                   exact.obstacles().end());
  std::vector<std::size_t> todo;  // the obstacles that get a field, in scene order
  for (std::size_t j = 0; j < exact.size(); ++j) {
    const std::shared_ptr<const Obstacle>& obstacle = exact.obstacles()[j];
    if (isFileKind(obstacle->kind()) && j < specs.size() && specs[j].file() != nullptr)
      todo.push_back(j);
  }
  // Several fields are built at once, the threads shared among them; each
  // field and its cache file are the same whatever the sharing. The first
  // failure in scene order is the one thrown.
  const unsigned threads = workerCount(options.threads);
  const auto concurrent =
      static_cast<unsigned>(std::max<std::size_t>(1, std::min<std::size_t>(threads, todo.size())));
  DistanceFieldOptions each = options;
  each.threads = std::max(1u, threads / concurrent);
  std::vector<DistanceFieldInfo> entries(todo.size());
  std::vector<std::exception_ptr> failures(todo.size());
  std::mutex progress_mutex;
  std::size_t done = 0;
  auto tell = [&](const std::string& obstacle) {
    if (!progress) return;
    const std::lock_guard<std::mutex> lock(progress_mutex);
    if (obstacle.empty()) ++done;
    progress(done, todo.size(), obstacle);
  };
  auto one = [&](std::size_t t) {
    const std::size_t j = todo[t];
    tell(exact.obstacles()[j]->name());
    // A lumen's field is its solid's, negated: the same grid, build and
    // cache entry as the solid's own.
    const auto* lumen = dynamic_cast<const ComplementObstacle*>(exact.obstacles()[j].get());
    const std::shared_ptr<const Obstacle>& obstacle =
        lumen != nullptr ? lumen->innerPointer() : exact.obstacles()[j];
    const DistanceFieldOptions& options = each;  // this build's share of the threads
    DistanceFieldInfo& entry = entries[t];
    std::shared_ptr<const DistanceField> field;
    if (cache.enabled()) {
      const std::uint64_t key = distanceFieldKey(*obstacle, specs[j], options);
      const std::string key_hex = hex(key);
      field = readCachedField(cache, key_hex, key, *obstacle, entry);
      if (field == nullptr) {
        field = DistanceField::build(*obstacle, options, &entry);
        cache.write(key_hex, kFieldCacheKind, field->encode(key));
      }
      entry.cache_file = cache.path(key_hex, kFieldCacheKind);
    } else {
      field = DistanceField::build(*obstacle, options, &entry);
    }
    if (lumen != nullptr) {
      auto complement = std::make_shared<ComplementObstacle>(field);
      complement->setName(lumen->name());
      out[j] = std::move(complement);
    } else {
      out[j] = field;
    }
  };
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (std::size_t t = next++; t < todo.size(); t = next++) {
      try {
        one(t);
      } catch (...) {
        failures[t] = std::current_exception();
      }
      tell("");
    }
  };
  std::vector<std::thread> pool;
  for (unsigned w = 1; w < concurrent; ++w) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  for (const std::exception_ptr& failure : failures)
    if (failure) std::rethrow_exception(failure);
  if (info != nullptr) info->insert(info->end(), entries.begin(), entries.end());
  return ObstacleSet(std::move(out));
}

}  // namespace cannula::geometry
