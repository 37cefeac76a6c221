#include "voxel_field.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

namespace cannula::geometry::detail {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Most nodes along one axis (as DistanceField's own grids).
constexpr std::int64_t kMaxAxisNodes = std::int64_t{1} << 20;

// One line: d[q] = min over p of (q - p)^2 + f[p]. v and z: scratch of n and
// n + 1 entries.
void transformLine(const double* f, int n, double* d, int* v, double* z) {
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (f[q] == kInf) continue;
    const double fq = f[q] + double(q) * double(q);
    if (k < 0) {
      k = 0;
      v[0] = q;
      z[0] = -kInf;
      z[1] = kInf;
      continue;
    }
    double s;
    for (;;) {
      const int p = v[k];
      s = (fq - (f[p] + double(p) * double(p))) / (2.0 * double(q - p));
      if (s > z[k]) break;
      --k;  // z[0] is -infinity: k stays >= 0
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kInf;
  }
  if (k < 0) {
    std::fill(d, d + n, kInf);
    return;
  }
  int j = 0;
  for (int q = 0; q < n; ++q) {
    while (z[j + 1] < double(q)) ++j;
    const double e = double(q - v[j]);
    d[q] = e * e + f[v[j]];
  }
}

// Runs job(begin, end) over [0, count) in `workers` shares.
template <class Job>
void inShares(std::size_t count, unsigned workers, Job&& job) {
  const std::size_t n = std::max<std::size_t>(1, std::min<std::size_t>(workers, count));
  std::vector<std::thread> pool;
  for (std::size_t w = 1; w < n; ++w)
    pool.emplace_back([&, w] { job(count * w / n, count * (w + 1) / n); });
  job(0, count / n);
  for (std::thread& t : pool) t.join();
}

}  // namespace

void squaredDistanceTransform(std::vector<double>& f, const std::array<int, 3>& n,
                              unsigned workers) {
  const std::size_t stride[3] = {1, static_cast<std::size_t>(n[0]),
                                 static_cast<std::size_t>(n[0]) * static_cast<std::size_t>(n[1])};
  for (int axis = 0; axis < 3; ++axis) {
    const int len = n[static_cast<std::size_t>(axis)];
    if (len < 1) return;
    const std::size_t lines = f.size() / static_cast<std::size_t>(len);
    const std::size_t step = stride[axis];
    const auto size = static_cast<std::uint32_t>(len);  // 1 .. 2^31
    inShares(lines, workers, [&, size](std::size_t begin, std::size_t end) {
      std::vector<double> in(size), out(size), z(std::size_t{size} + 1);
      std::vector<int> v(size);
      for (std::size_t line = begin; line < end; ++line) {
        // The line's first node: lines of axis a are indexed by the other
        // two coordinates, lower one fastest.
        std::size_t first;
        if (axis == 0) {
          first = line * static_cast<std::size_t>(len);
        } else if (axis == 1) {
          const std::size_t x = line % stride[1], zz = line / stride[1];
          first = zz * stride[2] + x;
        } else {
          first = line;
        }
        for (int q = 0; q < len; ++q) in[static_cast<std::size_t>(q)] = f[first + q * step];
        transformLine(in.data(), len, out.data(), v.data(), z.data());
        for (int q = 0; q < len; ++q) f[first + q * step] = out[static_cast<std::size_t>(q)];
      }
    });
  }
}

std::optional<VoxelField> buildFromVoxels(const OctreeObstacle::Lattice& lattice,
                                          const DistanceFieldOptions& options, unsigned workers) {
  if (lattice.boxes.empty() || !(lattice.cell > 0.0) || !std::isfinite(lattice.cell) ||
      !(options.cell > 0.0) || !(options.margin > 0.0) || !std::isfinite(options.margin) ||
      !lattice.origin_W.allFinite())
    return std::nullopt;
  // The lattice refined m times (a map coarser than the cell asked for) or
  // every j-th node of it kept (a finer map): the grid's cell h = j * fine,
  // fine = lattice.cell / m, is at most options.cell, give or take a
  // relative 1e-6 (a resolution written in decimal, as binvox does, is not
  // exactly the cell asked for). The transforms run on the fine lattice.
  const double ratio = lattice.cell / options.cell;
  if (!(ratio <= double(kMaxAxisNodes)) || !(1.0 / ratio <= double(kMaxAxisNodes)))
    return std::nullopt;
  const auto m = static_cast<std::int64_t>(std::max(1.0, std::ceil(ratio * (1.0 - 1e-6))));
  const auto j_step =
      m > 1 ? std::int64_t{1}
            : static_cast<std::int64_t>(std::max(1.0, std::floor((1.0 + 1e-6) / ratio)));
  const double fine = lattice.cell / double(m);
  const double pad_nodes = std::ceil(options.margin / (fine * double(j_step)));
  if (!(pad_nodes <= double(kMaxAxisNodes))) return std::nullopt;
  const auto pad = static_cast<std::int64_t>(pad_nodes) * j_step;  // in fine cells

  std::array<std::int64_t, 3> lo, hi;
  lo.fill(std::numeric_limits<std::int64_t>::max());
  hi.fill(std::numeric_limits<std::int64_t>::min());
  for (const auto& box : lattice.boxes)
    for (std::size_t a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], box[a]);
      hi[a] = std::max(hi[a], box[a + 3]);
    }
  VoxelField out;
  Grid g;                               // the fine lattice's nodes
  std::array<std::int64_t, 3> first{};  // fine lattice index of node (0, 0, 0)
  double count = 1.0, kept = 1.0;
  for (std::size_t a = 0; a < 3; ++a) {
    // Octree lattice indices are below 2^17 in magnitude: no overflow.
    const std::int64_t span = (hi[a] - lo[a]) * m + 2 * pad;
    const std::int64_t nodes = (span + j_step - 1) / j_step + 1;  // kept, covering the span
    if (nodes > kMaxAxisNodes) return std::nullopt;
    first[a] = lo[a] * m - pad;
    out.grid.n[a] = static_cast<int>(nodes);
    g.n[a] = static_cast<int>((nodes - 1) * j_step + 1);
    count *= double(g.n[a]);
    kept *= double(nodes);
  }
  if (count > double(options.max_nodes) || kept > double(options.max_nodes)) return std::nullopt;
  g.cell = fine;
  out.grid.cell = fine * double(j_step);
  for (int a = 0; a < 3; ++a)
    g.origin[a] = lattice.origin_W[a] + fine * double(first[static_cast<std::size_t>(a)]);
  out.grid.origin = g.origin;

  // Cells (between fine nodes), x fastest: 1 where a box covers the cell.
  Grid cell_grid;  // its "nodes" are the cells, indexed as Grid indexes nodes
  cell_grid.n = {g.n[0] - 1, g.n[1] - 1, g.n[2] - 1};
  const std::array<int, 3>& nc = cell_grid.n;
  auto cellIndex = [&](int i, int j, int k) { return cell_grid.index(i, j, k); };
  std::vector<std::uint8_t> cells(cell_grid.count(), 0);
  for (const auto& box : lattice.boxes) {
    int b[3], e[3];
    for (std::size_t a = 0; a < 3; ++a) {
      b[a] = static_cast<int>(box[a] * m - first[a]);
      e[a] = static_cast<int>(box[a + 3] * m - first[a]);
    }
    for (int k = b[2]; k < e[2]; ++k)
      for (int j = b[1]; j < e[1]; ++j)
        std::fill_n(cells.begin() + static_cast<std::ptrdiff_t>(cellIndex(b[0], j, k)), e[0] - b[0],
                    std::uint8_t{1});
  }
  // Whether cell (i, j, k) is covered; cells past the grid are not.
  auto covered = [&](int i, int j, int k) {
    return i >= 0 && j >= 0 && k >= 0 && i < nc[0] && j < nc[1] && k < nc[2] &&
           cells[cellIndex(i, j, k)] != 0;
  };
  // A node touches the eight cells it is a corner of.
  auto touching = [&](int i, int j, int k, bool want) {
    for (int q = 0; q < 8; ++q)
      if (covered(i - ((q & 1) ? 1 : 0), j - ((q & 2) ? 1 : 0), k - ((q & 4) ? 1 : 0)) == want)
        return true;
    return false;
  };

  const std::size_t total = g.count();
  std::vector<double> f(total);
  // Outside: distance to the nearest node of a covered cell's closure.
  inShares(static_cast<std::size_t>(g.n[2]), workers, [&](std::size_t kb, std::size_t ke) {
    for (auto k = static_cast<int>(kb); k < static_cast<int>(ke); ++k)
      for (int j = 0; j < g.n[1]; ++j)
        for (int i = 0; i < g.n[0]; ++i) f[g.index(i, j, k)] = touching(i, j, k, true) ? 0.0 : kInf;
  });
  squaredDistanceTransform(f, g.n, workers);
  // The grid's node (i, j, k) is the fine node j_step (i, j, k).
  const Grid& kept_grid = out.grid;
  const auto jj = static_cast<int>(j_step);
  out.values.resize(kept_grid.count());
  bool any_inside = false;
  for (int k = 0; k < kept_grid.n[2]; ++k)
    for (int j = 0; j < kept_grid.n[1]; ++j)
      for (int i = 0; i < kept_grid.n[0]; ++i) {
        out.values[kept_grid.index(i, j, k)] =
            static_cast<float>(fine * std::sqrt(f[g.index(jj * i, jj * j, jj * k)]));
        any_inside = any_inside || covered(jj * i, jj * j, jj * k);
      }
  if (!any_inside) return out;
  // Inside: minus the distance to the nearest node of an uncovered cell's
  // closure (the grid's border nodes are such nodes: cells past it are free).
  inShares(static_cast<std::size_t>(g.n[2]), workers, [&](std::size_t kb, std::size_t ke) {
    for (auto k = static_cast<int>(kb); k < static_cast<int>(ke); ++k)
      for (int j = 0; j < g.n[1]; ++j)
        for (int i = 0; i < g.n[0]; ++i)
          f[g.index(i, j, k)] = touching(i, j, k, false) ? 0.0 : kInf;
  });
  squaredDistanceTransform(f, g.n, workers);
  for (int k = 0; k < kept_grid.n[2]; ++k)
    for (int j = 0; j < kept_grid.n[1]; ++j)
      for (int i = 0; i < kept_grid.n[0]; ++i)
        if (covered(jj * i, jj * j, jj * k))
          out.values[kept_grid.index(i, j, k)] =
              -static_cast<float>(fine * std::sqrt(f[g.index(jj * i, jj * j, jj * k)]));
  return out;
}

}  // namespace cannula::geometry::detail
