#include "mesh_topology.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

namespace cannula::geometry::detail {

namespace {

using Vec3 = Eigen::Vector3d;

// See MeshObstacle's class comment for what these bound.
constexpr double kMaxCoordinate = 1e60;
constexpr double kMinDiagonal = 1e-50;
constexpr double kZeroArea = 1e-12;  // width / longest edge: collinear corners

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

void flipTriangle(Tri& t, std::array<int, 3>& neighbour) {
  // Corners (0, 1, 2) -> (0, 2, 1): edge slots 0 and 2 trade places.
  std::swap(t[1], t[2]);
  std::swap(neighbour[0], neighbour[2]);
}

// Neighbours across edges of exactly two uses.
std::vector<std::array<int, 3>> linkNeighbours(const std::vector<Tri>& tris) {
  std::vector<std::array<int, 3>> neighbour(tris.size(), {-1, -1, -1});
  const std::vector<EdgeUse> uses = sortedEdgeUses(tris);
  forEachEdge(uses, [&](std::size_t i, std::size_t j) {
    if (j - i != 2) return;
    neighbour[uses[i].face][uses[i].k] = uses[i + 1].face;
    neighbour[uses[i + 1].face][uses[i + 1].k] = uses[i].face;
  });
  return neighbour;
}

// Does triangle t traverse the edge (u -> v) in that direction?
bool sameDirection(const Tri& t, int u, int v) {
  for (int k = 0; k < 3; ++k)
    if (t[k] == u && t[(k + 1) % 3] == v) return true;
  return false;
}

// The component of `seed` (across neighbours), each triangle's flip to
// agree with the seed in flip[] (opposite directions, as given, agree).
void collectComponent(std::size_t seed, const std::vector<Tri>& tris,
                      const std::vector<std::array<int, 3>>& neighbour, std::vector<int>& flip,
                      std::vector<int>& component) {
  std::vector<int> stack;
  component.clear();
  flip[seed] = 0;
  stack.push_back(static_cast<int>(seed));
  while (!stack.empty()) {
    const int f = stack.back();
    stack.pop_back();
    component.push_back(f);
    for (int k = 0; k < 3; ++k) {
      const int g = neighbour[f][k];
      if (g < 0 || flip[g] >= 0) continue;
      // Flips compose.
      flip[g] = flip[f] ^ (sameDirection(tris[g], tris[f][k], tris[f][(k + 1) % 3]) ? 1 : 0);
      stack.push_back(g);
    }
  }
}

// The volume the component bounds with its boundary coned off from the
// boundary's centroid (any point for a closed one), times 6.
double coneVolume(const std::vector<int>& component, const std::vector<Tri>& tris,
                  const std::vector<std::array<int, 3>>& neighbour, const std::vector<Vec3>& V) {
  Vec3 o = Vec3::Zero();
  int boundary = 0;
  for (int f : component)
    for (int k = 0; k < 3; ++k)
      if (neighbour[f][k] < 0) o += V[tris[f][k]] + V[tris[f][(k + 1) % 3]], boundary += 2;
  o = boundary > 0 ? Vec3(o / boundary) : V[tris[component.front()][0]];
  double volume = 0.0;
  for (int f : component)
    volume += (V[tris[f][0]] - o).dot((V[tris[f][1]] - o).cross(V[tris[f][2]] - o));
  return volume;
}

// Each component consistently (a non-orientable one as far as it goes),
// then outward.
void orientOutward(std::vector<Tri>& tris, std::vector<std::array<int, 3>>& neighbour,
                   const std::vector<Vec3>& V) {
  std::vector<int> flip(tris.size(), -1);
  std::vector<int> component;
  for (std::size_t seed = 0; seed < tris.size(); ++seed) {
    if (flip[seed] >= 0) continue;
    collectComponent(seed, tris, neighbour, flip, component);
    for (int f : component)
      if (flip[f]) flipTriangle(tris[f], neighbour[f]);
    if (coneVolume(component, tris, neighbour, V) < 0)
      for (int f : component) flipTriangle(tris[f], neighbour[f]);
  }
}

void countDefects(Topology& out) {
  const std::vector<EdgeUse> uses = sortedEdgeUses(out.tris);
  forEachEdge(uses, [&](std::size_t i, std::size_t j) {
    if (j - i == 1) {
      ++out.open;
    } else if (j - i > 2) {
      ++out.non_manifold;
    } else {
      const Tri& t = out.tris[uses[i].face];
      if (sameDirection(out.tris[uses[i + 1].face], t[uses[i].k], t[(uses[i].k + 1) % 3]))
        ++out.misoriented;
    }
  });
}

// The vertices of open edges, sorted, each once.
std::vector<int> openEdgeVertices(const std::vector<Tri>& tris) {
  std::vector<int> open;
  const std::vector<EdgeUse> uses = sortedEdgeUses(tris);
  forEachEdge(uses, [&](std::size_t i, std::size_t j) {
    if (j - i != 1) return;
    open.push_back(static_cast<int>(uses[i].key >> 32));
    open.push_back(static_cast<int>(uses[i].key & 0xffffffffu));
  });
  std::sort(open.begin(), open.end());
  open.erase(std::unique(open.begin(), open.end()), open.end());
  return open;
}

// The cap edges: the triangles' boundary as a 1-chain, reversed, (from, to)
// with multiplicity repeated, sorted.
std::vector<std::pair<int, int>> capEdges(const std::vector<Tri>& tris) {
  std::vector<std::pair<int, int>> cap_edges;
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
  std::sort(cap_edges.begin(), cap_edges.end());
  return cap_edges;
}

// A loop closed by a fan from its centroid (appended to V), or one triangle
// for a loop of three.
void emitCap(const std::vector<int>& loop, std::vector<Vec3>& V, std::vector<Tri>& caps) {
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
}

}  // namespace

double relativeWidth(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double longest2 =
      std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  return longest2 > 0 ? (b - a).cross(c - a).norm() / longest2 : 0.0;
}

WeldedVertices weldVertices(const std::vector<Vec3>& vertices) {
  WeldedVertices out;
  out.index.assign(vertices.size(), -1);
  std::unordered_map<VertexKey, int, VertexKeyHash> index;
  index.reserve(vertices.size());
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    const Vec3& v = vertices[i];
    if (!v.allFinite())
      throw std::invalid_argument("vertex " + std::to_string(i) + " is not finite");
    auto [it, inserted] = index.emplace(keyOf(v), static_cast<int>(out.vertices.size()));
    if (inserted) out.vertices.push_back(v);
    out.index[i] = it->second;
  }
  return out;
}

KeptTriangles dropRepeatedCorners(const TriangleMesh& mesh, const WeldedVertices& welded) {
  KeptTriangles out;
  out.triangles.reserve(mesh.triangles.size());
  const int n_in = static_cast<int>(mesh.vertices.size());
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    Tri t = mesh.triangles[f];
    for (int& i : t) {
      if (i < 0 || i >= n_in)
        throw std::invalid_argument("triangle " + std::to_string(f) + " refers to vertex " +
                                    std::to_string(i) + " of " + std::to_string(n_in));
      i = welded.index[i];
    }
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      ++out.repeated_dropped;
      continue;
    }
    out.triangles.push_back(t);
    const auto& W = welded.vertices;
    out.zero_area.push_back(relativeWidth(W[t[0]], W[t[1]], W[t[2]]) <= kZeroArea);
  }
  if (out.triangles.empty())
    throw std::invalid_argument("no triangle with three distinct vertices");
  if (std::find(out.zero_area.begin(), out.zero_area.end(), 0) == out.zero_area.end())
    throw std::invalid_argument("every triangle has zero area");
  return out;
}

UsedBox boundUsedVertices(const std::vector<Tri>& triangles, const std::vector<Vec3>& vertices) {
  std::vector<std::uint8_t> used(vertices.size(), 0);
  for (const Tri& t : triangles)
    for (int i : t) used[i] = 1;
  Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
  for (std::size_t i = 0; i < vertices.size(); ++i)
    if (used[i]) lo = lo.cwiseMin(vertices[i]), hi = hi.cwiseMax(vertices[i]);
  const double largest = std::max(lo.cwiseAbs().maxCoeff(), hi.cwiseAbs().maxCoeff());
  if (largest > kMaxCoordinate) {
    std::ostringstream s;
    s << "coordinates reach " << largest << " scene units; beyond " << kMaxCoordinate
      << " distance computations overflow";
    throw std::invalid_argument(s.str());
  }
  UsedBox out;
  out.box.min = lo;
  out.box.max = hi;
  out.diagonal = (hi - lo).norm();
  if (!(out.diagonal >= kMinDiagonal)) {
    std::ostringstream s;
    s << "the mesh spans " << out.diagonal << " scene units; below " << kMinDiagonal
      << " distance computations underflow";
    throw std::invalid_argument(s.str());
  }
  return out;
}

Topology analyseEdges(std::vector<Tri> tris, const std::vector<Vec3>& V, bool orient) {
  Topology out;
  out.neighbour = linkNeighbours(tris);
  if (orient) orientOutward(tris, out.neighbour, V);
  out.tris = std::move(tris);
  countDefects(out);
  return out;
}

namespace {

// Union-find parents (smaller index the root) of open-edge vertices within
// `tolerance` of each other, found through grid cells of that size.
using Parents = std::unordered_map<int, int>;

int rootOf(const Parents& parent, int v) {
  while (true) {
    const auto it = parent.find(v);
    if (it == parent.end() || it->second == v) return v;
    v = it->second;
  }
}

Parents unionNearby(const std::vector<int>& open, const std::vector<Vec3>& V, double tolerance,
                    const Vec3& lo) {
  struct CellHash {
    // In unsigned arithmetic, where wrapping is defined: cell indices reach
    // 1e13 and more (a box diagonal over 1e-9 of it), and their products with
    // the primes overflow a signed 64-bit integer.
    std::size_t operator()(const std::array<std::int64_t, 3>& c) const {
      const auto u = [](std::int64_t x) { return static_cast<std::uint64_t>(x); };
      return static_cast<std::size_t>((u(c[0]) * 73856093u) ^ (u(c[1]) * 19349663u) ^
                                      (u(c[2]) * 83492791u));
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
  Parents parent;
  for (int v : open) {
    const auto c = cellOf(V[v]);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find({c[0] + dx, c[1] + dy, c[2] + dz});
          if (it == grid.end()) continue;
          for (int u : it->second) {
            if (u == v || (V[u] - V[v]).norm() > tolerance) continue;
            const int ru = rootOf(parent, u), rv = rootOf(parent, v);
            if (ru != rv) parent[std::max(ru, rv)] = std::min(ru, rv);
          }
        }
  }
  return parent;
}

}  // namespace

std::size_t snapOpenVertices(std::vector<Tri>& tris, const std::vector<Vec3>& V, double tolerance,
                             const Vec3& lo) {
  const std::vector<int> open = openEdgeVertices(tris);
  const Parents parent = unionNearby(open, V, tolerance, lo);
  std::size_t moved = 0;
  for (int v : open)
    if (rootOf(parent, v) != v) ++moved;
  if (moved == 0) return 0;
  for (Tri& t : tris)
    for (int& i : t) i = rootOf(parent, i);
  tris.erase(
      std::remove_if(tris.begin(), tris.end(),
                     [](const Tri& t) { return t[0] == t[1] || t[1] == t[2] || t[0] == t[2]; }),
      tris.end());
  return moved;
}

void dropDanglingZeroArea(std::vector<Tri>& tris, const std::vector<std::uint8_t>& zero_area,
                          const std::vector<Vec3>& V, bool orient, Topology& topo,
                          MeshTopology* report) {
  const auto zero_count =
      static_cast<std::size_t>(std::count(zero_area.begin(), zero_area.end(), 1));
  report->zero_area_kept = zero_count;
  if (topo.defects() == 0 || zero_count == 0) return;
  std::vector<Tri> without;
  for (std::size_t f = 0; f < tris.size(); ++f)
    if (!zero_area[f]) without.push_back(tris[f]);
  if (without.empty()) return;
  Topology other = analyseEdges(without, V, orient);
  if (other.defects() < topo.defects()) {
    topo = std::move(other);
    tris = std::move(without);
    report->zero_area_kept = 0;
    report->zero_area_dropped = zero_count;
  }
}

void weldOpenEdges(const std::vector<Tri>& tris, const std::vector<Vec3>& V, bool orient,
                   double tolerance, const Vec3& lo, Topology& topo, MeshTopology* report) {
  if (topo.open == 0) return;
  std::vector<Tri> snapped = tris;
  const std::size_t moved = snapOpenVertices(snapped, V, tolerance, lo);
  if (moved == 0 || snapped.empty()) return;
  Topology other = analyseEdges(snapped, V, orient);
  if (other.defects() < topo.defects()) {
    topo = std::move(other);
    report->vertices_snapped = moved;
  }
}

MeshSign decideSign(bool surface, bool closed) {
  return surface  ? MeshSign::kUnsigned
         : closed ? MeshSign::kPseudonormal
                  : MeshSign::kWindingNumber;
}

std::vector<Vec3> keepUsedVertices(std::vector<Tri>& triangles, const std::vector<Vec3>& vertices) {
  std::vector<Vec3> V;
  std::vector<int> remap(vertices.size(), -1);
  for (Tri& t : triangles)
    for (int& i : t) {
      if (remap[i] < 0) {
        remap[i] = static_cast<int>(V.size());
        V.push_back(vertices[i]);
      }
      i = remap[i];
    }
  return V;
}

std::vector<Tri> capHoles(const std::vector<Tri>& tris, std::vector<Vec3>& V, std::size_t* loops) {
  const std::vector<std::pair<int, int>> cap_edges = capEdges(tris);
  *loops = 0;
  std::vector<Tri> caps;
  if (cap_edges.empty()) return caps;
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
          ++*loops;
          emitCap(std::vector<int>(path.begin() + static_cast<std::ptrdiff_t>(at), path.end()), V,
                  caps);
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

std::string describeTopology(bool closed, MeshSign sign, const MeshTopology& t) {
  std::ostringstream s;
  if (closed) {
    s << "closed";
    if (t.holes > 0)  // MeshObstacleOptions::cap_holes
      s << " after capping " << t.holes << (t.holes == 1 ? " boundary loop" : " boundary loops")
        << " (" << t.cap_triangles << " cap triangles, part of the obstacle)";
  } else {
    s << "not closed (" << t.open_edges << " open edges, " << t.non_manifold_edges
      << " non-manifold, " << t.misoriented_edges << " misoriented)";
  }
  switch (sign) {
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

}  // namespace cannula::geometry::detail
