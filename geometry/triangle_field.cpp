#include "triangle_field.h"

#include <Eigen/Geometry>
#include <algorithm>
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
// start[v + 1]).
struct VertexRings {
  std::vector<std::uint32_t> start, ring;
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
  return r;
}

double triangleDistance(const TriangleMesh& tm, const Vec3& p, std::size_t f) {
  return (p - closestOnTriangle(p, corner(tm, f, 0), corner(tm, f, 1), corner(tm, f, 2)).point)
      .norm();
}

// From a node's triangle, step to a triangle sharing a vertex with it while
// that is nearer: a local minimum on the surface. Neighbours' triangles
// alone drift as the front moves out (the nearest triangle of a far node is
// often nobody else's), which this corrects.
void descend(const TriangleMesh& tm, const VertexRings& rings, const Grid& g, std::size_t idx,
             TriangleField& field) {
  const Vec3 p = g.point(idx);
  auto f = static_cast<std::size_t>(field.nearest[idx]);
  double best = triangleDistance(tm, p, f);
  for (int step = 0; step < 1000; ++step) {
    std::size_t next = f;
    for (int v : tm.triangles[f])
      for (std::uint32_t r = rings.start[static_cast<std::size_t>(v)];
           r < rings.start[static_cast<std::size_t>(v) + 1]; ++r) {
        if (rings.ring[r] == f) continue;
        const double d = triangleDistance(tm, p, rings.ring[r]);
        if (d < best) best = d, next = rings.ring[r];
      }
    if (next == f) break;
    f = next;
  }
  if (static_cast<float>(best) < field.dist[idx]) {
    field.dist[idx] = static_cast<float>(best);
    field.nearest[idx] = static_cast<std::int32_t>(f);
  }
}

// The exact signed distance at each seed (threads take shares for the
// winding number, a tree walk each); sign[]: 1 outside, 2 inside.
void signSeeds(const MeshObstacle& mesh, const Grid& g, const std::vector<std::uint32_t>& seeds,
               std::size_t begin, std::size_t end, TriangleField& field,
               std::vector<std::uint8_t>& sign) {
  for (std::size_t s = begin; s < end; ++s) {
    const std::size_t idx = seeds[s];
    const double d = field.nearest[idx] >= 0
                         ? mesh.signedDistanceToTriangle(
                               g.point(idx), static_cast<std::size_t>(field.nearest[idx]))
                         : mesh.signedDistance(g.point(idx));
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

void propagate(const TriangleMesh& tm, const Grid& g, const std::vector<std::uint8_t>& exact,
               TriangleField& field) {
  const VertexRings rings = vertexRings(tm);
  std::deque<std::uint32_t> queue;
  std::vector<std::uint8_t> queued(exact.size(), 0);
  for (std::size_t idx = 0; idx < exact.size(); ++idx)
    if (exact[idx]) {
      queue.push_back(static_cast<std::uint32_t>(idx));
      queued[idx] = 1;
    }
  while (!queue.empty()) {
    const std::size_t idx = queue.front();
    queue.pop_front();
    queued[idx] = 0;
    if (!exact[idx]) descend(tm, rings, g, idx, field);
    const auto f = static_cast<std::size_t>(field.nearest[idx]);
    const Vec3 &a = corner(tm, f, 0), &b = corner(tm, f, 1), &c = corner(tm, f, 2);
    forEachNeighbour(g, idx, [&](std::size_t m) {
      if (exact[m] || field.nearest[m] == static_cast<std::int32_t>(f)) return;
      const Vec3 p = g.point(m);
      // Compared as stored, so every update strictly lowers a float: the
      // propagation ends.
      const auto d = static_cast<float>((p - closestOnTriangle(p, a, b, c).point).norm());
      if (d < field.dist[m]) {
        field.dist[m] = d;
        field.nearest[m] = static_cast<std::int32_t>(f);
        if (!queued[m]) {
          queued[m] = 1;
          queue.push_back(static_cast<std::uint32_t>(m));
        }
      }
    });
  }
}

void fillUnreached(const MeshObstacle& mesh, const Grid& g, TriangleField& field) {
  // Every neighbour's triangle answered a non-finite distance, as rounding
  // can make a sliver triangle do.
  for (std::size_t idx = 0; idx < field.dist.size(); ++idx)
    if (!std::isfinite(field.dist[idx])) {
      field.dist[idx] = static_cast<float>(std::abs(mesh.signedDistance(g.point(idx))));
      field.nearest[idx] = -1;
    }
}

void assignSigns(const MeshObstacle& mesh, const Grid& g, const std::vector<std::uint8_t>& exact,
                 TriangleField& field) {
  // The mesh's own sign at the node, from its nearest triangle: the
  // pseudonormal, or the winding number of the triangles and caps (which
  // the boundary mesh includes). A node outside the band is more than 1.5
  // cells from the surface, so it and any neighbour (one cell away) are on
  // the same side.
  const std::size_t count = field.dist.size();
  std::vector<std::uint8_t> sign(count, 0);  // 0 unknown, 1 outside, 2 inside
  std::vector<std::uint32_t> seeds;
  for (std::size_t idx = 0; idx < count; ++idx)
    if (exact[idx] || field.nearest[idx] < 0) seeds.push_back(static_cast<std::uint32_t>(idx));
  if (mesh.sign() == MeshSign::kWindingNumber) {
    const std::size_t workers =
        std::min<std::size_t>(workerCount(), std::max<std::size_t>(seeds.size(), 1));
    std::vector<std::thread> pool;
    for (std::size_t w = 0; w < workers; ++w)
      pool.emplace_back([&, w] {
        signSeeds(mesh, g, seeds, seeds.size() * w / workers, seeds.size() * (w + 1) / workers,
                  field, sign);
      });
    for (std::thread& t : pool) t.join();
  } else {
    signSeeds(mesh, g, seeds, 0, seeds.size(), field, sign);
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

std::vector<float> buildFromTriangles(const MeshObstacle& mesh, const Grid& g) {
  const TriangleMesh tm = *mesh.boundaryMesh();
  const double band = 1.5 * g.cell;
  TriangleField field = seedBand(tm, g, band, workerCount());
  const std::vector<std::uint8_t> exact = markExact(field.dist, band);
  propagate(tm, g, exact, field);
  fillUnreached(mesh, g, field);
  // A surface: unsigned, like the mesh's own distance.
  if (mesh.sign() != MeshSign::kUnsigned) assignSigns(mesh, g, exact, field);
  return std::move(field.dist);
}

}  // namespace cannula::geometry::detail
