#include "cannula/geometry/mesh_obstacle.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "triangle_bvh.h"
#include "triangle_distance.h"

namespace cannula::geometry {

namespace {

using Vec3 = Eigen::Vector3d;
using Tri = std::array<int, 3>;
using detail::closestOnTriangle;
using detail::Feature;
using detail::TrianglePoint;

// See the class comment for what these bound.
constexpr double kMaxCoordinate = 1e60;
constexpr double kMinDiagonal = 1e-50;
constexpr double kSliver = 1e-8;      // width / longest edge: normal decided by rounding
constexpr double kZeroArea = 1e-12;   // width / longest edge: collinear corners
constexpr double kSnap = 1e-9;        // of the box diagonal, open-edge vertices only
constexpr double kBeta = 2.0;         // far-field expansion beyond 2 radii
constexpr double kOnSurface = 1e-10;  // of the box diagonal

struct VertexKey {
  std::uint64_t bits[3];
  bool operator==(const VertexKey& o) const {
    return bits[0] == o.bits[0] && bits[1] == o.bits[1] && bits[2] == o.bits[2];
  }
};
struct VertexKeyHash {
  std::size_t operator()(const VertexKey& k) const {
    std::uint64_t h = 1469598103934665603ull;
    for (std::uint64_t b : k.bits) h = (h ^ b) * 1099511628211ull + (h >> 29);
    return static_cast<std::size_t>(h);
  }
};

VertexKey keyOf(const Vec3& v) {
  VertexKey k;
  for (int i = 0; i < 3; ++i) {
    const double x = v[i] + 0.0;  // -0 and +0 weld
    std::memcpy(&k.bits[i], &x, sizeof x);
  }
  return k;
}

double cornerAngle(const Vec3& at, const Vec3& u, const Vec3& v) {
  const Vec3 e1 = u - at, e2 = v - at;
  return std::atan2(e1.cross(e2).norm(), e1.dot(e2));
}

// |cross| / longest^2: the triangle's width over its longest edge.
double relativeWidth(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double longest2 =
      std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  return longest2 > 0 ? (b - a).cross(c - a).norm() / longest2 : 0.0;
}

// A directed edge of face `face` (from corner k to k+1), keyed by its
// undirected vertex pair; sorted by key, then face, uses of one edge are adjacent.
struct EdgeUse {
  std::uint64_t key;
  int face;
  int k;
};

std::uint64_t edgeKey(int u, int v) {
  const auto a = static_cast<std::uint64_t>(std::min(u, v)),
             b = static_cast<std::uint64_t>(std::max(u, v));
  return a << 32 | b;
}

std::vector<EdgeUse> sortedEdgeUses(const std::vector<Tri>& tris) {
  std::vector<EdgeUse> uses;
  uses.reserve(3 * tris.size());
  for (std::size_t f = 0; f < tris.size(); ++f)
    for (int k = 0; k < 3; ++k)
      uses.push_back({edgeKey(tris[f][k], tris[f][(k + 1) % 3]), static_cast<int>(f), k});
  std::sort(uses.begin(), uses.end(), [](const EdgeUse& x, const EdgeUse& y) {
    return x.key < y.key || (x.key == y.key && x.face < y.face);
  });
  return uses;
}

// Calls visit(first, last) for each run of uses of one undirected edge.
template <typename Visit>
void forEachEdge(const std::vector<EdgeUse>& uses, Visit&& visit) {
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i;
    while (j < uses.size() && uses[j].key == uses[i].key) ++j;
    visit(i, j);
    i = j;
  }
}

// Triangles after orientation, their neighbours across edges of exactly two
// uses (slot k: the edge from corner k to k+1) and the defective edges.
struct Topology {
  std::vector<Tri> tris;
  std::vector<std::array<int, 3>> neighbour;
  std::size_t open = 0, non_manifold = 0, misoriented = 0;
  std::size_t defects() const { return open + non_manifold + misoriented; }
};

void flipTriangle(Tri& t, std::array<int, 3>& neighbour) {
  // Corners (0, 1, 2) -> (0, 2, 1): edge slots 0 and 2 trade places.
  std::swap(t[1], t[2]);
  std::swap(neighbour[0], neighbour[2]);
}

Topology analyse(std::vector<Tri> tris, const std::vector<Vec3>& V, bool orient) {
  Topology out;
  const std::size_t nf = tris.size();
  out.neighbour.assign(nf, {-1, -1, -1});
  {
    const std::vector<EdgeUse> uses = sortedEdgeUses(tris);
    forEachEdge(uses, [&](std::size_t i, std::size_t j) {
      if (j - i != 2) return;
      out.neighbour[uses[i].face][uses[i].k] = uses[i + 1].face;
      out.neighbour[uses[i + 1].face][uses[i + 1].k] = uses[i].face;
    });
  }
  // Does face g traverse the edge (u -> v) in the same direction?
  auto sameDirection = [&](int g, int u, int v) {
    for (int k = 0; k < 3; ++k)
      if (tris[g][k] == u && tris[g][(k + 1) % 3] == v) return true;
    return false;
  };
  if (orient) {
    // Each component consistently (a non-orientable one as far as it goes),
    // then outward: the volume it bounds with its boundary coned off from
    // the boundary's centroid (any point for a closed one).
    std::vector<int> flip(nf, -1);
    std::vector<int> stack, component;
    for (std::size_t seed = 0; seed < nf; ++seed) {
      if (flip[seed] >= 0) continue;
      component.clear();
      flip[seed] = 0;
      stack.push_back(static_cast<int>(seed));
      while (!stack.empty()) {
        const int f = stack.back();
        stack.pop_back();
        component.push_back(f);
        for (int k = 0; k < 3; ++k) {
          const int g = out.neighbour[f][k];
          if (g < 0 || flip[g] >= 0) continue;
          // Opposite directions (as given) agree; flips compose.
          flip[g] = flip[f] ^ (sameDirection(g, tris[f][k], tris[f][(k + 1) % 3]) ? 1 : 0);
          stack.push_back(g);
        }
      }
      for (int f : component)
        if (flip[f]) flipTriangle(tris[f], out.neighbour[f]);
      Vec3 o = Vec3::Zero();
      int boundary = 0;
      for (int f : component)
        for (int k = 0; k < 3; ++k)
          if (out.neighbour[f][k] < 0) o += V[tris[f][k]] + V[tris[f][(k + 1) % 3]], boundary += 2;
      o = boundary > 0 ? Vec3(o / boundary) : V[tris[component.front()][0]];
      double volume = 0.0;
      for (int f : component)
        volume += (V[tris[f][0]] - o).dot((V[tris[f][1]] - o).cross(V[tris[f][2]] - o));
      if (volume < 0)
        for (int f : component) flipTriangle(tris[f], out.neighbour[f]);
    }
  }
  const std::vector<EdgeUse> uses = sortedEdgeUses(tris);
  forEachEdge(uses, [&](std::size_t i, std::size_t j) {
    if (j - i == 1) {
      ++out.open;
    } else if (j - i > 2) {
      ++out.non_manifold;
    } else {
      const Tri& t = tris[uses[i].face];
      if (sameDirection(uses[i + 1].face, t[uses[i].k], t[(uses[i].k + 1) % 3])) ++out.misoriented;
    }
  });
  out.tris = std::move(tris);
  return out;
}

// Welds vertices of open edges closer than `tolerance` (union by grid cells
// of that size and their neighbours); returns the number of vertices moved.
std::size_t snapOpenVertices(std::vector<Tri>& tris, const std::vector<Vec3>& V, double tolerance,
                             const Vec3& lo) {
  std::vector<int> open;
  {
    const std::vector<EdgeUse> uses = sortedEdgeUses(tris);
    forEachEdge(uses, [&](std::size_t i, std::size_t j) {
      if (j - i != 1) return;
      open.push_back(static_cast<int>(uses[i].key >> 32));
      open.push_back(static_cast<int>(uses[i].key & 0xffffffffu));
    });
  }
  std::sort(open.begin(), open.end());
  open.erase(std::unique(open.begin(), open.end()), open.end());
  struct CellHash {
    std::size_t operator()(const std::array<std::int64_t, 3>& c) const {
      return static_cast<std::size_t>((c[0] * 73856093) ^ (c[1] * 19349663) ^ (c[2] * 83492791));
    }
  };
  auto cellOf = [&](const Vec3& v) {
    std::array<std::int64_t, 3> c{};
    for (int a = 0; a < 3; ++a)
      c[a] = static_cast<std::int64_t>(std::floor((v[a] - lo[a]) / tolerance));
    return c;
  };
  std::unordered_map<std::array<std::int64_t, 3>, std::vector<int>, CellHash> grid;
  for (int v : open) grid[cellOf(V[v])].push_back(v);
  std::unordered_map<int, int> parent;
  auto root = [&](int v) {
    while (true) {
      const auto it = parent.find(v);
      if (it == parent.end() || it->second == v) return v;
      v = it->second;
    }
  };
  for (int v : open) {
    const auto c = cellOf(V[v]);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find({c[0] + dx, c[1] + dy, c[2] + dz});
          if (it == grid.end()) continue;
          for (int u : it->second) {
            if (u == v || (V[u] - V[v]).norm() > tolerance) continue;
            const int ru = root(u), rv = root(v);
            if (ru != rv) parent[std::max(ru, rv)] = std::min(ru, rv);
          }
        }
  }
  std::size_t moved = 0;
  for (int v : open)
    if (root(v) != v) ++moved;
  if (moved == 0) return 0;
  for (Tri& t : tris)
    for (int& i : t) i = root(i);
  tris.erase(
      std::remove_if(tris.begin(), tris.end(),
                     [](const Tri& t) { return t[0] == t[1] || t[1] == t[2] || t[0] == t[2]; }),
      tris.end());
  return moved;
}

// The caps: the triangles' boundary as a 1-chain (net uses of each edge),
// reversed, split into simple loops, each closed by a fan from its centroid.
// Appends centroid vertices to V and returns the cap triangles.
std::vector<Tri> capHoles(const std::vector<Tri>& tris, std::vector<Vec3>& V, std::size_t* loops) {
  std::vector<std::pair<int, int>> cap_edges;  // (from, to), multiplicity repeated
  {
    const std::vector<EdgeUse> uses = sortedEdgeUses(tris);
    forEachEdge(uses, [&](std::size_t i, std::size_t j) {
      const int lo = static_cast<int>(uses[i].key >> 32),
                hi = static_cast<int>(uses[i].key & 0xffffffffu);
      int net = 0;  // uses lo -> hi minus uses hi -> lo
      for (std::size_t u = i; u < j; ++u) net += tris[uses[u].face][uses[u].k] == lo ? 1 : -1;
      // The cap runs against the triangles' boundary.
      for (int m = 0; m < std::abs(net); ++m)
        cap_edges.emplace_back(net > 0 ? hi : lo, net > 0 ? lo : hi);
    });
  }
  *loops = 0;
  std::vector<Tri> caps;
  if (cap_edges.empty()) return caps;
  std::sort(cap_edges.begin(), cap_edges.end());
  // Out-edges of each vertex: a range of cap_edges; next unused one per vertex.
  std::unordered_map<int, std::size_t> next;
  for (std::size_t e = 0; e < cap_edges.size(); ++e)
    if (e == 0 || cap_edges[e].first != cap_edges[e - 1].first) next[cap_edges[e].first] = e;
  auto take = [&](int v) -> int {  // -1 when v has no unused out-edge
    const auto it = next.find(v);
    if (it == next.end() || it->second >= cap_edges.size() || cap_edges[it->second].first != v)
      return -1;
    return cap_edges[it->second++].second;
  };
  auto emit = [&](const std::vector<int>& loop) {
    ++*loops;
    if (loop.size() == 3) {
      caps.push_back({loop[0], loop[1], loop[2]});
      return;
    }
    Vec3 c = Vec3::Zero();
    for (int v : loop) c += V[v];
    V.push_back(c / static_cast<double>(loop.size()));
    const int centre = static_cast<int>(V.size()) - 1;
    for (std::size_t i = 0; i < loop.size(); ++i)
      caps.push_back({centre, loop[i], loop[(i + 1) % loop.size()]});
  };
  // Every vertex has as many cap edges in as out (the boundary of a
  // boundary is empty), so a walk only ends where it began; a vertex met
  // again closes a simple loop.
  std::unordered_map<int, std::size_t> on_path;
  std::vector<int> path;
  for (std::size_t e = 0; e < cap_edges.size(); ++e) {
    const int start = cap_edges[e].first;
    int to;
    while ((to = take(start)) >= 0) {
      path.assign(1, start);
      on_path.clear();
      on_path[start] = 0;
      int cur = to;
      while (true) {
        const auto it = on_path.find(cur);
        if (it != on_path.end()) {
          const std::size_t at = it->second;
          emit(std::vector<int>(path.begin() + static_cast<std::ptrdiff_t>(at), path.end()));
          for (std::size_t i = at + 1; i < path.size(); ++i) on_path.erase(path[i]);
          path.resize(at + 1);
        } else {
          on_path[cur] = path.size();
          path.push_back(cur);
        }
        if (path.size() == 1) break;  // back at the start
        cur = take(path.back());
        if (cur < 0) break;  // not reached: the chain is balanced
      }
    }
  }
  return caps;
}

}  // namespace

struct MeshObstacle::Impl {
  std::string type;
  std::vector<Vec3> vertices;  // welded, then cap centroids
  std::vector<Tri> triangles;  // the mesh's, then the caps
  std::size_t mesh_vertices = 0, mesh_triangles = 0;
  std::vector<Vec3> face_normal;             // unit, or zero for a zero-area triangle
  std::vector<std::array<Vec3, 3>> edge_pn;  // edge k: corner k to k+1
  std::vector<Vec3> vertex_pn;               // angle weighted
  // Features whose pseudonormal rounding decides, or that have none (a
  // vertex joining two fans): signs by winding number.
  std::vector<std::uint8_t> sliver_face;                 // per triangle
  std::vector<std::array<std::uint8_t, 3>> sliver_edge;  // per triangle edge
  std::vector<std::uint8_t> sliver_vertex;               // per vertex
  bool closed = false;
  MeshSign sign = MeshSign::kPseudonormal;
  MeshTopology topology;
  Aabb box;
  double diagonal = 0.0;
  detail::TriangleBvh bvh;
  // A closed mesh whose pseudonormal sign is positive far outside, so taken
  // to bound a solid: there the winding number (0 outside, >= 1 inside, as
  // for nested shells) says outside exactly where the pseudonormals do,
  // and a bounded query may use it to sign a far point.
  bool winding_agrees = false;

  struct Nearest {
    Vec3 point;
    double distance;  // signed unless a surface
    Vec3 normal;      // the feature's pseudonormal (closed) or face normal
    int triangle = -1;
    bool cut = false;  // distance is only a lower bound >= the upper bound asked
  };

  // As the unbounded query wherever |distance| <= bound (bound >= 0); else
  // possibly cut short: a distance in [bound, the true one], no triangle.
  Nearest nearest(const Vec3& p, double bound = INFINITY) const {
    if (!p.allFinite()) {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      return {Vec3::Constant(nan), nan, Vec3::Zero()};
    }
    if (bound < INFINITY && bound >= 0.0) {
      // Some margin over the square's rounding: a triangle at distance <=
      // bound is always found.
      const double bound2 = bound * bound * (1.0 + 1e-9);
      const detail::TriangleBvh::Nearest hit = bvh.nearest(p, bound2);
      if (hit.triangle >= 0) return onTriangle(p, hit.triangle, hit.point);
      // Every triangle is farther than the bound: only the sign is needed,
      // and only when p might be outside (inside, the bound does not apply).
      if (const auto outside = outsideBeyond(p, bound)) {
        Nearest out{p, *outside, Vec3::Zero()};
        out.cut = true;
        return out;
      }
    }
    const detail::TriangleBvh::Nearest hit = bvh.nearest(p);
    if (hit.triangle >= 0) return onTriangle(p, hit.triangle, hit.point);
    // Squared distances overflow: the box is as near as the triangles, to
    // within its diagonal (a lower bound, so still safe), and p is outside.
    const Vec3 q = p.cwiseMax(box.min).cwiseMin(box.max);
    return {q, (p - q).stableNorm(), Vec3::Zero()};
  }

  // For p farther than `bound` (> 0) from every triangle: a distance in
  // [bound, the true one] when p is outside, nothing when it is inside or
  // that is not known cheaply. Outside the box nothing is inside (the caps
  // lie in it); in it, the winding number (which decides the sign of a mesh
  // that is not closed, and agrees with the pseudonormals of a closed one
  // that bounds a solid, see winding_agrees) decides.
  std::optional<double> outsideBeyond(const Vec3& p, double bound) const {
    if (sign == MeshSign::kUnsigned) return bound;
    if (sign == MeshSign::kPseudonormal && !winding_agrees) return std::nullopt;
    const double to_box = (box.min - p).cwiseMax(p - box.max).cwiseMax(0.0).norm();
    if (to_box > 0.0) return std::max(bound, to_box);
    // The hint: p is at least `bound` from the surface (below the on-surface
    // tolerance, the exact distance is needed to decide as winding() does).
    const double w = winding(p, bound > kOnSurface * diagonal ? bound : -1.0);
    if (std::isfinite(w) && !(w > 0.5)) return bound;
    return std::nullopt;
  }

  // Exact off the surface up to the expansion's error, which is checked:
  // within 0.25 of an integer, or recomputed triangle by triangle unless p
  // is on the surface (distance < 0: not known yet).
  double winding(const Vec3& p, double distance) const {
    double w = bvh.windingNumber(p, kBeta);
    if (!(std::abs(w - std::nearbyint(w)) <= 0.25)) {
      if (distance < 0) {
        const detail::TriangleBvh::Nearest hit = bvh.nearest(p);
        distance = hit.triangle >= 0 ? std::sqrt(hit.distance2) : INFINITY;
      }
      if (distance > kOnSurface * diagonal) w = bvh.windingNumber(p, 0.0);
    }
    return w;
  }

  // The distance of p to triangle `tri`, whose nearest point is `best`,
  // signed as the class comment says.
  Nearest onTriangle(const Vec3& p, int tri, const TrianglePoint& best) const {
    Nearest out;
    out.triangle = tri;
    out.point = best.point;
    out.distance = (p - best.point).norm();
    out.normal = face_normal[tri];
    bool by_winding = sign == MeshSign::kWindingNumber;
    if (sign == MeshSign::kPseudonormal) {
      switch (best.feature) {
        case Feature::kFace:
          by_winding = sliver_face[tri] != 0;
          break;
        case Feature::kEdge:
          out.normal = edge_pn[tri][best.index];
          by_winding = sliver_edge[tri][best.index] != 0;
          break;
        case Feature::kVertex: {
          const int v = triangles[tri][best.index];
          out.normal = vertex_pn[v];
          by_winding = sliver_vertex[v] != 0;
          break;
        }
      }
      if (!by_winding && (p - best.point).dot(out.normal) < 0.0) out.distance = -out.distance;
    }
    if (by_winding && out.distance > 0.0) {
      const double w = winding(p, out.distance);
      if (!std::isfinite(w))
        out.distance = std::numeric_limits<double>::quiet_NaN();
      else if (w > 0.5)
        out.distance = -out.distance;
    }
    return out;
  }

  Nearest onTriangle(const Vec3& p, int tri) const {
    const Tri& t = triangles[tri];
    if (!p.allFinite()) return nearest(p);
    return onTriangle(p, tri, closestOnTriangle(p, vertices[t[0]], vertices[t[1]], vertices[t[2]]));
  }
};

MeshObstacle::MeshObstacle(const TriangleMesh& mesh_W, MeshObstacleOptions options) {
  auto impl = std::make_unique<Impl>();
  impl->type = options.type;
  MeshTopology& report = impl->topology;

  // Weld identical coordinates.
  std::vector<int> weld(mesh_W.vertices.size(), -1);
  std::unordered_map<VertexKey, int, VertexKeyHash> index;
  index.reserve(mesh_W.vertices.size());
  std::vector<Vec3> welded;
  for (std::size_t i = 0; i < mesh_W.vertices.size(); ++i) {
    const Vec3& v = mesh_W.vertices[i];
    if (!v.allFinite())
      throw std::invalid_argument("vertex " + std::to_string(i) + " is not finite");
    auto [it, inserted] = index.emplace(keyOf(v), static_cast<int>(welded.size()));
    if (inserted) welded.push_back(v);
    weld[i] = it->second;
  }

  // Drop triangles with a repeated vertex; keep every other one, noting the
  // zero-area ones (collinear corners) in case they only dangle.
  std::vector<Tri> tris;
  std::vector<std::uint8_t> zero_area;
  tris.reserve(mesh_W.triangles.size());
  const int n_in = static_cast<int>(mesh_W.vertices.size());
  for (std::size_t f = 0; f < mesh_W.triangles.size(); ++f) {
    Tri t = mesh_W.triangles[f];
    for (int& i : t) {
      if (i < 0 || i >= n_in)
        throw std::invalid_argument("triangle " + std::to_string(f) + " refers to vertex " +
                                    std::to_string(i) + " of " + std::to_string(n_in));
      i = weld[i];
    }
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      ++report.repeated_vertex_dropped;
      continue;
    }
    tris.push_back(t);
    zero_area.push_back(relativeWidth(welded[t[0]], welded[t[1]], welded[t[2]]) <= kZeroArea);
  }
  if (tris.empty()) throw std::invalid_argument("no triangle with three distinct vertices");
  if (std::find(zero_area.begin(), zero_area.end(), 0) == zero_area.end())
    throw std::invalid_argument("every triangle has zero area");

  // Bound the coordinates (of the vertices used).
  {
    std::vector<std::uint8_t> used(welded.size(), 0);
    for (const Tri& t : tris)
      for (int i : t) used[i] = 1;
    Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
    for (std::size_t i = 0; i < welded.size(); ++i)
      if (used[i]) lo = lo.cwiseMin(welded[i]), hi = hi.cwiseMax(welded[i]);
    const double largest = std::max(lo.cwiseAbs().maxCoeff(), hi.cwiseAbs().maxCoeff());
    if (largest > kMaxCoordinate) {
      std::ostringstream s;
      s << "coordinates reach " << largest << " scene units; beyond " << kMaxCoordinate
        << " distance computations overflow";
      throw std::invalid_argument(s.str());
    }
    impl->box.min = lo;
    impl->box.max = hi;
    impl->diagonal = (hi - lo).norm();
    if (!(impl->diagonal >= kMinDiagonal)) {
      std::ostringstream s;
      s << "the mesh spans " << impl->diagonal << " scene units; below " << kMinDiagonal
        << " distance computations underflow";
      throw std::invalid_argument(s.str());
    }
  }
  const std::vector<Vec3>& W = welded;

  // Topology; then the two repairs that cannot change the solid, each kept
  // only when it leaves fewer defective edges.
  Topology topo = analyse(tris, W, options.orient_outward);
  const auto zero_count =
      static_cast<std::size_t>(std::count(zero_area.begin(), zero_area.end(), 1));
  report.zero_area_kept = zero_count;
  if (topo.defects() > 0 && zero_count > 0) {
    std::vector<Tri> without;
    for (std::size_t f = 0; f < tris.size(); ++f)
      if (!zero_area[f]) without.push_back(tris[f]);
    if (!without.empty()) {
      Topology other = analyse(without, W, options.orient_outward);
      if (other.defects() < topo.defects()) {
        topo = std::move(other);
        tris = std::move(without);
        report.zero_area_kept = 0;
        report.zero_area_dropped = zero_count;
      }
    }
  }
  if (topo.open > 0) {
    std::vector<Tri> snapped = tris;
    const std::size_t moved = snapOpenVertices(snapped, W, kSnap * impl->diagonal, impl->box.min);
    if (moved > 0 && !snapped.empty()) {
      Topology other = analyse(snapped, W, options.orient_outward);
      if (other.defects() < topo.defects()) {
        topo = std::move(other);
        report.vertices_snapped = moved;
      }
    }
  }
  report.open_edges = topo.open;
  report.non_manifold_edges = topo.non_manifold;
  report.misoriented_edges = topo.misoriented;
  impl->closed = topo.defects() == 0;
  impl->sign = options.surface ? MeshSign::kUnsigned
               : impl->closed  ? MeshSign::kPseudonormal
                               : MeshSign::kWindingNumber;
  // Keep only the vertices used.
  impl->triangles = std::move(topo.tris);
  std::vector<Vec3>& V = impl->vertices;
  {
    std::vector<int> remap(welded.size(), -1);
    for (Tri& t : impl->triangles)
      for (int& i : t) {
        if (remap[i] < 0) {
          remap[i] = static_cast<int>(V.size());
          V.push_back(welded[i]);
        }
        i = remap[i];
      }
  }
  impl->box.min = impl->box.max = V.front();
  for (const Vec3& v : V) {
    impl->box.min = impl->box.min.cwiseMin(v);
    impl->box.max = impl->box.max.cwiseMax(v);
  }
  impl->diagonal = (impl->box.max - impl->box.min).norm();
  std::vector<std::array<int, 3>> neighbour = std::move(topo.neighbour);
  impl->mesh_vertices = V.size();
  impl->mesh_triangles = impl->triangles.size();
  if (impl->sign == MeshSign::kWindingNumber) {
    std::vector<Tri> caps = capHoles(impl->triangles, V, &report.holes);
    report.cap_triangles = caps.size();
    impl->triangles.insert(impl->triangles.end(), caps.begin(), caps.end());
    neighbour.resize(impl->triangles.size(), {-1, -1, -1});
  }

  // Normals, pseudonormals and the slivers whose normals rounding decides.
  const auto& T = impl->triangles;
  const std::size_t nf = T.size();
  impl->face_normal.resize(nf);
  impl->sliver_face.assign(nf, 0);
  impl->vertex_pn.assign(V.size(), Vec3::Zero());
  impl->sliver_vertex.assign(V.size(), 0);
  for (std::size_t f = 0; f < nf; ++f) {
    const Vec3 &a = V[T[f][0]], &b = V[T[f][1]], &c = V[T[f][2]];
    const Vec3 cross = (b - a).cross(c - a);
    const double norm = cross.norm();
    impl->face_normal[f] = norm > 0 ? Vec3(cross / norm) : Vec3::Zero();
    if (!(relativeWidth(a, b, c) > kSliver)) {
      impl->sliver_face[f] = 1;
      for (int v : T[f]) impl->sliver_vertex[v] = 1;
    }
    impl->vertex_pn[T[f][0]] += cornerAngle(a, b, c) * impl->face_normal[f];
    impl->vertex_pn[T[f][1]] += cornerAngle(b, c, a) * impl->face_normal[f];
    impl->vertex_pn[T[f][2]] += cornerAngle(c, a, b) * impl->face_normal[f];
  }
  if (impl->sign == MeshSign::kPseudonormal) {
    // A vertex whose triangles form more than one fan (two shells touching
    // at a point) has no meaningful pseudonormal: winding number there.
    // Corners (f, k) around one vertex are joined across shared edges.
    std::vector<int> parent(3 * nf);
    std::iota(parent.begin(), parent.end(), 0);
    auto root = [&](int c) {
      while (parent[c] != c) c = parent[c] = parent[parent[c]];
      return c;
    };
    for (std::size_t f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) {
        const int g = neighbour[f][k];  // across the edge from corner k to k+1
        for (int side = 0; side < 2; ++side) {
          const int v = T[f][(k + side) % 3];
          for (int kg = 0; kg < 3; ++kg)
            if (T[g][kg] == v) {
              const int a = root(static_cast<int>(3 * f) + (k + side) % 3), b = root(3 * g + kg);
              if (a != b) parent[std::max(a, b)] = std::min(a, b);
            }
        }
      }
    std::vector<int> fan(V.size(), -1);
    for (std::size_t f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) {
        const int v = T[f][k], r = root(static_cast<int>(3 * f) + k);
        if (fan[v] < 0)
          fan[v] = r;
        else if (fan[v] != r)
          impl->sliver_vertex[v] = 1;
      }
  }
  impl->edge_pn.resize(nf);
  impl->sliver_edge.resize(nf);
  for (std::size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const int g = neighbour[f][k];
      impl->edge_pn[f][k] = impl->face_normal[f] + (g >= 0 ? impl->face_normal[g] : Vec3::Zero());
      impl->sliver_edge[f][k] = impl->sliver_face[f] || (g >= 0 && impl->sliver_face[g]);
    }
  impl->bvh = detail::TriangleBvh(V, T);
  if (impl->sign == MeshSign::kPseudonormal) {
    const Vec3 far = impl->box.max + Vec3::Constant(impl->diagonal);
    impl->winding_agrees = impl->nearest(far).distance > 0.0;
  }
  impl_ = std::move(impl);
}

MeshObstacle::~MeshObstacle() = default;

double MeshObstacle::signedDistance(const Eigen::Vector3d& p_W) const {
  return impl_->nearest(p_W).distance;
}

DistanceResult MeshObstacle::distance(const Eigen::Vector3d& p_W) const {
  return distance(p_W, DistanceRequest::full());
}

DistanceResult MeshObstacle::distance(const Eigen::Vector3d& p_W,
                                      const DistanceRequest& request) const {
  const Impl::Nearest n = impl_->nearest(p_W, request.upper_bound);
  DistanceResult result;
  result.distance = n.distance;
  result.primitive_id = n.triangle;
  if (n.cut || !(request.nearest_point || request.gradient)) return result;
  result.nearest_W = n.point;
  result.has_nearest = n.point.allFinite();
  result.has_gradient = std::isfinite(n.distance);
  const Vec3 offset = p_W - n.point;
  const double norm = offset.norm();
  if (norm > 0.0 && std::isfinite(norm)) {
    result.gradient_W = (n.distance < 0 ? -1.0 : 1.0) * offset / norm;
  } else if (norm > 0.0) {
    result.gradient_W = (offset / offset.cwiseAbs().maxCoeff()).normalized();
  } else {
    const double nn = n.normal.norm();
    if (nn > 0.0) result.gradient_W = n.normal / nn;
  }
  return result;
}

double MeshObstacle::signedDistanceToTriangle(const Eigen::Vector3d& p_W,
                                              std::size_t triangle) const {
  if (triangle >= impl_->triangles.size())
    throw std::out_of_range("MeshObstacle::signedDistanceToTriangle: no triangle " +
                            std::to_string(triangle));
  return impl_->onTriangle(p_W, static_cast<int>(triangle)).distance;
}

double MeshObstacle::windingNumber(const Eigen::Vector3d& p_W) const {
  if (!p_W.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  return impl_->winding(p_W, -1.0);
}

Aabb MeshObstacle::bounds() const { return impl_->box; }

std::optional<TriangleMesh> MeshObstacle::boundaryMesh() const {
  TriangleMesh mesh;
  mesh.vertices = impl_->vertices;
  mesh.triangles = impl_->triangles;
  return mesh;
}

std::string MeshObstacle::type() const { return impl_->type; }
bool MeshObstacle::closed() const { return impl_->closed; }
MeshSign MeshObstacle::sign() const { return impl_->sign; }
const MeshTopology& MeshObstacle::topology() const { return impl_->topology; }
std::size_t MeshObstacle::triangleCount() const { return impl_->mesh_triangles; }
std::size_t MeshObstacle::vertexCount() const { return impl_->mesh_vertices; }

std::string MeshObstacle::describe() const {
  const MeshTopology& t = impl_->topology;
  std::ostringstream s;
  if (impl_->closed) {
    s << "closed";
  } else {
    s << "not closed (" << t.open_edges << " open edges, " << t.non_manifold_edges
      << " non-manifold, " << t.misoriented_edges << " misoriented)";
  }
  switch (impl_->sign) {
    case MeshSign::kPseudonormal:
      s << "; signed by pseudonormals";
      break;
    case MeshSign::kWindingNumber:
      s << "; inside decided by the generalised winding number, " << t.holes
        << (t.holes == 1 ? " hole" : " holes") << " capped (" << t.cap_triangles
        << " cap triangles, part of the obstacle)";
      break;
    case MeshSign::kUnsigned:
      s << "; a surface (unsigned distance), as asked";
      break;
  }
  if (t.zero_area_kept > 0) s << "; " << t.zero_area_kept << " zero-area triangles kept";
  if (t.zero_area_dropped > 0)
    s << "; " << t.zero_area_dropped << " dangling zero-area triangles dropped";
  if (t.vertices_snapped > 0)
    s << "; " << t.vertices_snapped << " open-edge vertices welded within 1e-9 of the box diagonal";
  return s.str();
}

}  // namespace cannula::geometry
