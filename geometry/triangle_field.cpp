#include "triangle_field.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <deque>
#include <limits>
#include <thread>

#include "triangle_distance.h"

namespace cannula::geometry::detail {

namespace {

using Vec3 = Eigen::Vector3d;

// Nodes whose box [lo, hi] overlaps, per axis; empty (first > last) when it
// misses the grid or is not finite.
void nodeRange(const Grid& g, const Vec3& lo, const Vec3& hi, int* first, int* last) {
  for (int a = 0; a < 3; ++a) {
    const double f = std::ceil((lo[a] - g.origin[a]) / g.cell);
    const double l = std::floor((hi[a] - g.origin[a]) / g.cell);
    if (!(f <= l) || !(l >= 0.0) || !(f <= g.n[a] - 1)) {
      first[a] = 0;
      last[a] = -1;
      continue;
    }
    first[a] = static_cast<int>(std::max(f, 0.0));
    last[a] = static_cast<int>(std::min(l, static_cast<double>(g.n[a] - 1)));
  }
}

const Vec3& corner(const TriangleMesh& tm, std::size_t f, int k) {
  return tm.vertices[static_cast<std::size_t>(tm.triangles[f][static_cast<std::size_t>(k)])];
}

// The nodes in z slab [k_begin, k_end) of seedBand.
void seedSlab(const TriangleMesh& tm, const Grid& g, double band, int k_begin, int k_end,
              TriangleField& field) {
  for (std::size_t f = 0; f < tm.triangles.size(); ++f) {
    const Vec3 &a = corner(tm, f, 0), &b = corner(tm, f, 1), &c = corner(tm, f, 2);
    int first[3], last[3];
    nodeRange(g, a.cwiseMin(b).cwiseMin(c) - Vec3::Constant(band),
              a.cwiseMax(b).cwiseMax(c) + Vec3::Constant(band), first, last);
    first[2] = std::max(first[2], k_begin);
    last[2] = std::min(last[2], k_end - 1);
    for (int k = first[2]; k <= last[2]; ++k)
      for (int j = first[1]; j <= last[1]; ++j)
        for (int i = first[0]; i <= last[0]; ++i) {
          const Vec3 p = g.point(i, j, k);
          const double d2 = (p - closestOnTriangle(p, a, b, c).point).squaredNorm();
          const std::size_t idx = g.index(i, j, k);
          const double cur = field.dist[idx];
          if (d2 < cur * cur) {
            field.dist[idx] = static_cast<float>(std::sqrt(d2));
            field.nearest[idx] = static_cast<std::int32_t>(f);
          }
        }
  }
}

// Triangles around each vertex: those of vertex v are ring[start[v] ..
// start[v + 1]); across[3 f + e]: the first other triangle on triangle f's
// edge e (from corner e to corner e + 1), -1 for none.
struct VertexRings {
  std::vector<std::uint32_t> start, ring;
  std::vector<std::int32_t> across;
  std::vector<std::array<Vec3, 3>> corners;  // per triangle, for locality
};

VertexRings vertexRings(const TriangleMesh& tm) {
  VertexRings r;
  r.start.assign(tm.vertices.size() + 1, 0);
  for (const auto& t : tm.triangles)
    for (int v : t) ++r.start[static_cast<std::size_t>(v) + 1];
  for (std::size_t v = 0; v < tm.vertices.size(); ++v) r.start[v + 1] += r.start[v];
  r.ring.resize(r.start.back());
  std::vector<std::uint32_t> fill(r.start.begin(), r.start.end() - 1);
  for (std::size_t f = 0; f < tm.triangles.size(); ++f)
    for (int v : tm.triangles[f])
      r.ring[fill[static_cast<std::size_t>(v)]++] = static_cast<std::uint32_t>(f);
  r.corners.resize(tm.triangles.size());
  for (std::size_t f = 0; f < tm.triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) r.corners[f][static_cast<std::size_t>(k)] = corner(tm, f, k);
  r.across.assign(3 * tm.triangles.size(), -1);
  for (std::size_t f = 0; f < tm.triangles.size(); ++f)
    for (std::size_t e = 0; e < 3; ++e) {
      const auto a = static_cast<std::size_t>(tm.triangles[f][e]);
      const int b = tm.triangles[f][(e + 1) % 3];
      for (std::uint32_t k = r.start[a]; k < r.start[a + 1]; ++k) {
        const auto& w = tm.triangles[r.ring[k]];
        if (r.ring[k] != f && (w[0] == b || w[1] == b || w[2] == b)) {
          r.across[3 * f + e] = static_cast<std::int32_t>(r.ring[k]);
          break;
        }
      }
    }
  return r;
}

TrianglePoint closest(const VertexRings& r, const Vec3& p, std::size_t f) {
  const std::array<Vec3, 3>& c = r.corners[f];
  return closestOnTriangle(p, c[0], c[1], c[2]);
}

// From a node's triangle, walk to nearer triangles across its edges (and,
// when its nearest point is a corner, around that corner) until none is
// nearer: a local minimum on the surface (what the walk misses, the
// correction passes of propagate find from the neighbours). Neighbours' triangles alone drift
// as the front moves out (the nearest triangle of a far node is often nobody
// else's), which this corrects.
void descend(const TriangleMesh& tm, const VertexRings& rings, const Vec3& p, std::size_t f,
             TrianglePoint at, std::int32_t* tri, float* dist) {
  double best = (p - at.point).squaredNorm();
  for (int step = 0; step < 1000; ++step) {
    std::size_t next = f;
    TrianglePoint next_at = at;
    auto consider = [&](std::uint32_t t) {
      if (t == f || t == next) return;
      const TrianglePoint q = closest(rings, p, t);
      const double d2 = (p - q.point).squaredNorm();
      if (d2 < best) best = d2, next = t, next_at = q;
    };
    for (int e = 0; e < 3; ++e) {
      const std::int32_t t = rings.across[3 * f + static_cast<std::size_t>(e)];
      if (t >= 0) consider(static_cast<std::uint32_t>(t));
    }
    auto aroundCorner = [&](int k) {
      const auto a = static_cast<std::size_t>(tm.triangles[f][static_cast<std::size_t>(k % 3)]);
      for (std::uint32_t r = rings.start[a]; r < rings.start[a + 1]; ++r) consider(rings.ring[r]);
    };
    if (at.feature == Feature::kVertex) aroundCorner(at.index);
    if (next == f) break;
    f = next;
    at = next_at;
  }
  const auto d = static_cast<float>(std::sqrt(best));
  if (d < *dist) {
    *dist = d;
    *tri = static_cast<std::int32_t>(f);
  }
}

// Layer `layer` of a slab of propagate (nodes lo..hi-1): nodes order[begin,
// end), each from its 26 neighbours in the slab's earlier layers (each
// distinct triangle tried once). The diagonal neighbours bring the
// triangles a front moving at an angle to the axes would otherwise only
// reach through the correction passes: on the skull (533k triangles) they
// halve the passes' work and lower the worst excess over the exact distance
// from 0.25 to 0.16 cells.
void propagateNodes(const TriangleMesh& tm, const VertexRings& rings, const Grid& g,
                    const std::vector<std::uint32_t>& layer_of,
                    const std::vector<std::uint32_t>& order, std::size_t begin, std::size_t end,
                    std::uint32_t layer, std::size_t lo, std::size_t hi, TriangleField& field) {
  for (std::size_t o = begin; o < end; ++o) {
    const std::size_t idx = order[o];
    const Vec3 p = g.point(idx);
    double best = std::numeric_limits<double>::infinity();
    std::int32_t tri = -1;
    TrianglePoint at;
    std::array<std::int32_t, 26> tried;
    std::size_t n_tried = 0;
    forEachNeighbour26(g, idx, [&](std::size_t m) {
      if (m < lo || m >= hi || layer_of[m] >= layer) return;  // another slab's, or not yet
      const std::int32_t t = field.nearest[m];
      if (t < 0 || std::find(tried.begin(), tried.begin() + n_tried, t) != tried.begin() + n_tried)
        return;
      tried[n_tried++] = t;
      const TrianglePoint q = closest(rings, p, static_cast<std::size_t>(t));
      const double d2 = (p - q.point).squaredNorm();
      if (d2 < best) best = d2, tri = t, at = q;
    });
    if (tri < 0) continue;  // no neighbour's triangle gave a finite distance
    descend(tm, rings, p, static_cast<std::size_t>(tri), at, &field.nearest[idx], &field.dist[idx]);
  }
}

// A correction pass of propagate over the nodes active[begin, end): each
// tries every neighbour's triangle, as the state was when the pass began,
// and walks from any nearer one; improvements go to `out` (applied after
// the pass, so the result does not depend on the threads).
struct Update {
  std::uint32_t idx;
  std::int32_t tri;
  float dist;
};

void correctNodes(const TriangleMesh& tm, const VertexRings& rings, const Grid& g,
                  const std::vector<std::uint32_t>& active, std::size_t begin, std::size_t end,
                  const TriangleField& field, std::vector<Update>& out) {
  for (std::size_t a = begin; a < end; ++a) {
    const std::size_t idx = active[a];
    const Vec3 p = g.point(idx);
    const std::int32_t own = field.nearest[idx];
    float best = field.dist[idx];
    std::int32_t tri = -1;
    TrianglePoint at;
    forEachNeighbour(g, idx, [&](std::size_t m) {
      const std::int32_t t = field.nearest[m];
      if (t < 0 || t == own || t == tri) return;
      if (own >= 0) {  // own's walk ended having tried the triangles across its edges
        const std::int32_t* across = &rings.across[3 * static_cast<std::size_t>(own)];
        if (t == across[0] || t == across[1] || t == across[2]) return;
      }
      const TrianglePoint q = closest(rings, p, static_cast<std::size_t>(t));
      const auto d = static_cast<float>((p - q.point).norm());
      if (d < best) best = d, tri = t, at = q;
    });
    if (tri < 0) continue;
    Update u{static_cast<std::uint32_t>(idx), own, field.dist[idx]};
    descend(tm, rings, p, static_cast<std::size_t>(tri), at, &u.tri, &u.dist);
    if (u.dist < field.dist[idx]) out.push_back(u);
  }
}

// The exact signed distance at each seed (threads take shares where a sign
// costs a tree walk); sign[]: 1 outside, 2 inside.
void signSeeds(const TriangleFieldSource& source, const Grid& g,
               const std::vector<std::uint32_t>& seeds, std::size_t begin, std::size_t end,
               TriangleField& field, std::vector<std::uint8_t>& sign) {
  for (std::size_t s = begin; s < end; ++s) {
    const std::size_t idx = seeds[s];
    const double d = field.nearest[idx] >= 0
                         ? source.signedDistanceToTriangle(
                               g.point(idx), static_cast<std::size_t>(field.nearest[idx]))
                         : source.signedDistance(g.point(idx));
    field.dist[idx] = static_cast<float>(d);
    sign[idx] = d < 0.0 ? 2 : 1;
  }
}

}  // namespace

TriangleField seedBand(const TriangleMesh& tm, const Grid& g, double band, unsigned workers) {
  TriangleField field;
  field.dist.assign(g.count(), std::numeric_limits<float>::infinity());
  field.nearest.assign(g.count(), -1);
  // Threads take slabs of z, so each node is written by one thread only.
  const int n = static_cast<int>(std::min<unsigned>(workers, static_cast<unsigned>(g.n[2])));
  std::vector<std::thread> pool;
  for (int w = 0; w < n; ++w)
    pool.emplace_back(
        [&, w] { seedSlab(tm, g, band, g.n[2] * w / n, g.n[2] * (w + 1) / n, field); });
  for (std::thread& t : pool) t.join();
  return field;
}

std::vector<std::uint8_t> markExact(const std::vector<float>& dist, double band) {
  // Their nearest triangle is within the band, so it was tried.
  std::vector<std::uint8_t> exact(dist.size(), 0);
  for (std::size_t idx = 0; idx < dist.size(); ++idx)
    if (dist[idx] <= band) exact[idx] = 1;
  return exact;
}

// Slabs of propagate's first pass.
constexpr int kSlabs = 8;

void propagate(const TriangleMesh& tm, const Grid& g, const std::vector<std::uint8_t>& exact,
               TriangleField& field, unsigned workers) {
  const VertexRings rings = vertexRings(tm);
  // The grid in a fixed number of slabs of z (fixed, not one per thread, so
  // that the result does not depend on the threads), each on its own: layers
  // of breadth-first steps from the slab's exact nodes (layer 0), each node
  // pulling from its neighbours in the slab's earlier layers.
  constexpr std::uint32_t kUnreached = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> layer_of(exact.size(), kUnreached);
  const std::size_t nxy = static_cast<std::size_t>(g.n[0]) * static_cast<std::size_t>(g.n[1]);
  const int slabs = std::min(kSlabs, g.n[2]);
  auto slab = [&](int s) {
    const std::size_t lo = nxy * static_cast<std::size_t>(g.n[2] * s / slabs),
                      hi = nxy * static_cast<std::size_t>(g.n[2] * (s + 1) / slabs);
    // order: the slab's nodes layer by layer, layer L being order[starts[L], starts[L + 1]).
    std::vector<std::uint32_t> order;
    for (std::size_t idx = lo; idx < hi; ++idx)
      if (exact[idx]) {
        layer_of[idx] = 0;
        order.push_back(static_cast<std::uint32_t>(idx));
      }
    std::vector<std::size_t> starts{0, order.size()};
    for (std::size_t head = 0; head < order.size();) {
      const std::size_t end = order.size();
      for (; head < end; ++head) {
        const std::size_t idx = order[head];
        forEachNeighbour(g, idx, [&](std::size_t m) {
          if (m < lo || m >= hi || layer_of[m] != kUnreached) return;
          layer_of[m] = layer_of[idx] + 1;
          order.push_back(static_cast<std::uint32_t>(m));
        });
      }
      if (order.size() > end) starts.push_back(order.size());
    }
    for (std::size_t L = 1; L + 1 < starts.size(); ++L)
      propagateNodes(tm, rings, g, layer_of, order, starts[L], starts[L + 1],
                     static_cast<std::uint32_t>(L), lo, hi, field);
  };
  {
    std::atomic<int> next{0};
    auto work = [&] {
      for (int s = next++; s < slabs; s = next++) slab(s);
    };
    std::vector<std::thread> pool;
    for (unsigned w = 1; w < std::min<unsigned>(workers, static_cast<unsigned>(slabs)); ++w)
      pool.emplace_back(work);
    work();
    for (std::thread& t : pool) t.join();
  }
  constexpr std::size_t kMinShare = 2048;
  // The layers pass triangles outward only; where the nearest triangle
  // comes from the side (around a hole's rim, across a medial axis, from
  // another slab) the
  // nodes are corrected in passes, each over the neighbours of the nodes the
  // last one improved, until none improves (every update strictly lowers a
  // float: the passes end).
  std::vector<std::uint32_t> active;
  for (std::size_t idx = 0; idx < exact.size(); ++idx)
    if (!exact[idx]) active.push_back(static_cast<std::uint32_t>(idx));
  std::vector<std::uint8_t> marked(exact.size(), 0);
  while (!active.empty()) {
    const std::size_t size = active.size();
    const std::size_t n =
        std::max<std::size_t>(1, std::min<std::size_t>(workers, size / kMinShare));
    std::vector<std::vector<Update>> updates(n);
    std::vector<std::thread> pool;
    for (std::size_t w = 1; w < n; ++w)
      pool.emplace_back([&, w] {
        correctNodes(tm, rings, g, active, size * w / n, size * (w + 1) / n, field, updates[w]);
      });
    correctNodes(tm, rings, g, active, 0, size / n, field, updates[0]);
    for (std::thread& t : pool) t.join();
    active.clear();
    for (const std::vector<Update>& list : updates)
      for (const Update& u : list) {
        field.dist[u.idx] = u.dist;
        field.nearest[u.idx] = u.tri;
        forEachNeighbour(g, u.idx, [&](std::size_t m) {
          if (exact[m] || marked[m]) return;
          marked[m] = 1;
          active.push_back(static_cast<std::uint32_t>(m));
        });
      }
    std::sort(active.begin(), active.end());
    for (std::uint32_t idx : active) marked[idx] = 0;
  }
}

void fillUnreached(const TriangleFieldSource& source, const Grid& g, TriangleField& field) {
  // Every neighbour's triangle answered a non-finite distance, as rounding
  // can make a sliver triangle do.
  for (std::size_t idx = 0; idx < field.dist.size(); ++idx)
    if (!std::isfinite(field.dist[idx])) {
      field.dist[idx] = static_cast<float>(std::abs(source.signedDistance(g.point(idx))));
      field.nearest[idx] = -1;
    }
}

void assignSigns(const TriangleFieldSource& source, const Grid& g,
                 const std::vector<std::uint8_t>& exact, TriangleField& field,
                 unsigned workers_wanted) {
  // The source's own sign at the node, from its nearest triangle: a mesh's
  // pseudonormal, or the winding number of the triangles and caps (which
  // the boundary mesh includes); a label map's voxel. A node outside the
  // band is more than a cell from the surface (the band is at least that),
  // so it and any neighbour (one cell away) are on the same side.
  const std::size_t count = field.dist.size();
  std::vector<std::uint8_t> sign(count, 0);  // 0 unknown, 1 outside, 2 inside
  std::vector<std::uint32_t> seeds;
  for (std::size_t idx = 0; idx < count; ++idx)
    if (exact[idx] || field.nearest[idx] < 0) seeds.push_back(static_cast<std::uint32_t>(idx));
  if (source.costlySign()) {
    const std::size_t workers =
        std::min<std::size_t>(workers_wanted, std::max<std::size_t>(seeds.size(), 1));
    std::vector<std::thread> pool;
    for (std::size_t w = 0; w < workers; ++w)
      pool.emplace_back([&, w] {
        signSeeds(source, g, seeds, seeds.size() * w / workers, seeds.size() * (w + 1) / workers,
                  field, sign);
      });
    for (std::thread& t : pool) t.join();
  } else {
    signSeeds(source, g, seeds, 0, seeds.size(), field, sign);
  }
  std::deque<std::uint32_t> front(seeds.begin(), seeds.end());
  while (!front.empty()) {
    const std::size_t idx = front.front();
    front.pop_front();
    forEachNeighbour(g, idx, [&](std::size_t m) {
      if (sign[m] != 0) return;
      sign[m] = sign[idx];
      if (sign[m] == 2) field.dist[m] = -field.dist[m];
      front.push_back(static_cast<std::uint32_t>(m));
    });
  }
}

std::vector<float> buildFromTriangles(const TriangleMesh& tm, const TriangleFieldSource& source,
                                      const Grid& g, double band, unsigned workers) {
  TriangleField field = seedBand(tm, g, band, workers);
  const std::vector<std::uint8_t> exact = markExact(field.dist, band);
  propagate(tm, g, exact, field, workers);
  fillUnreached(source, g, field);
  // A surface: unsigned, like the mesh's own distance.
  if (source.isSigned()) assignSigns(source, g, exact, field, workers);
  return std::move(field.dist);
}

std::vector<float> buildFromTriangles(const MeshObstacle& mesh, const Grid& g, unsigned workers) {
  return buildFromTriangles(*mesh.boundaryMesh(), MeshFieldSource(mesh), g, 1.5 * g.cell, workers);
}

double LabelmapFieldSource::signedDistanceToTriangle(const Eigen::Vector3d& p,
                                                     std::size_t f) const {
  const std::array<int, 3>& t = tm_.triangles[f];
  const Vec3& a = tm_.vertices[static_cast<std::size_t>(t[0])];
  const Vec3& b = tm_.vertices[static_cast<std::size_t>(t[1])];
  const Vec3& c = tm_.vertices[static_cast<std::size_t>(t[2])];
  const double d = (p - closestOnTriangle(p, a, b, c).point).norm();
  return labels_.contains(p) ? -d : d;
}

std::vector<float> buildFromTriangles(const LabelmapObstacle& labels, const Grid& g,
                                      unsigned workers) {
  const TriangleMesh tm = *labels.boundaryMesh();
  return buildFromTriangles(tm, LabelmapFieldSource(labels, tm), g, std::sqrt(3.0) * g.cell,
                            workers);
}

}  // namespace cannula::geometry::detail
