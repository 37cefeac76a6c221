#include "cannula/geometry/mesh_obstacle.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <optional>
#include <stdexcept>

#include "cache_bytes.h"
#include "cannula/core/disk_cache.h"
#include "mesh_topology.h"
#include "triangle_bvh.h"
#include "triangle_distance.h"

namespace cannula::geometry {

namespace {

using Vec3 = Eigen::Vector3d;
using Tri = std::array<int, 3>;
using detail::closestOnTriangle;
using detail::Feature;
using detail::TrianglePoint;

constexpr double kSliver = 1e-8;      // width / longest edge: normal decided by rounding
constexpr double kSnap = 1e-9;        // of the box diagonal, open-edge vertices only
constexpr double kBeta = 2.0;         // far-field expansion beyond 2 radii
constexpr double kOnSurface = 1e-10;  // of the box diagonal

double cornerAngle(const Vec3& at, const Vec3& u, const Vec3& v) {
  const Vec3 e1 = u - at, e2 = v - at;
  return std::atan2(e1.cross(e2).norm(), e1.dot(e2));
}

}  // namespace

struct MeshObstacle::Impl {
  ObstacleKind kind = ObstacleKind::kMesh;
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

  // Box of the vertices and its diagonal.
  void fitBox() {
    box.min = box.max = vertices.front();
    for (const Vec3& v : vertices) {
      box.min = box.min.cwiseMin(v);
      box.max = box.max.cwiseMax(v);
    }
    diagonal = (box.max - box.min).norm();
  }

  // Face normals, angle-weighted vertex pseudonormals and the slivers whose
  // normals rounding decides.
  void buildFaceNormals() {
    const auto& V = vertices;
    const auto& T = triangles;
    const std::size_t nf = T.size();
    face_normal.resize(nf);
    sliver_face.assign(nf, 0);
    vertex_pn.assign(V.size(), Vec3::Zero());
    sliver_vertex.assign(V.size(), 0);
    for (std::size_t f = 0; f < nf; ++f) {
      const Vec3 &a = V[T[f][0]], &b = V[T[f][1]], &c = V[T[f][2]];
      const Vec3 cross = (b - a).cross(c - a);
      const double norm = cross.norm();
      face_normal[f] = norm > 0 ? Vec3(cross / norm) : Vec3::Zero();
      if (!(detail::relativeWidth(a, b, c) > kSliver)) {
        sliver_face[f] = 1;
        for (int v : T[f]) sliver_vertex[v] = 1;
      }
      vertex_pn[T[f][0]] += cornerAngle(a, b, c) * face_normal[f];
      vertex_pn[T[f][1]] += cornerAngle(b, c, a) * face_normal[f];
      vertex_pn[T[f][2]] += cornerAngle(c, a, b) * face_normal[f];
    }
  }

  // A vertex whose triangles form more than one fan (two shells touching at
  // a point) has no meaningful pseudonormal: winding number there. Corners
  // (f, k) around one vertex are joined across shared edges.
  void markSplitFans(const std::vector<std::array<int, 3>>& neighbour) {
    const auto& T = triangles;
    const std::size_t nf = T.size();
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
    std::vector<int> fan(vertices.size(), -1);
    for (std::size_t f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) {
        const int v = T[f][k], r = root(static_cast<int>(3 * f) + k);
        if (fan[v] < 0)
          fan[v] = r;
        else if (fan[v] != r)
          sliver_vertex[v] = 1;
      }
  }

  // Edge pseudonormals (the sum of the two face normals) and sliver edges.
  void buildEdgePseudonormals(const std::vector<std::array<int, 3>>& neighbour) {
    const std::size_t nf = triangles.size();
    edge_pn.resize(nf);
    sliver_edge.resize(nf);
    for (std::size_t f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) {
        const int g = neighbour[f][k];
        edge_pn[f][k] = face_normal[f] + (g >= 0 ? face_normal[g] : Vec3::Zero());
        sliver_edge[f][k] = sliver_face[f] || (g >= 0 && sliver_face[g]);
      }
  }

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
  impl->kind = options.kind;
  MeshTopology& report = impl->topology;
  const bool orient = options.orient_outward;

  const detail::WeldedVertices welded = detail::weldVertices(mesh_W.vertices);
  const std::vector<Vec3>& W = welded.vertices;
  detail::KeptTriangles kept = detail::dropRepeatedCorners(mesh_W, welded);
  report.repeated_vertex_dropped = kept.repeated_dropped;
  const detail::UsedBox used = detail::boundUsedVertices(kept.triangles, W);

  // Topology; then the two repairs that cannot change the solid, each kept
  // only when it leaves fewer defective edges.
  detail::Topology topo = detail::analyseEdges(kept.triangles, W, orient);
  detail::dropDanglingZeroArea(kept.triangles, kept.zero_area, W, orient, topo, &report);
  detail::weldOpenEdges(kept.triangles, W, orient, kSnap * used.diagonal, used.box.min, topo,
                        &report);
  // MeshObstacleOptions::cap_holes: the boundary loops closed by fans that
  // are part of the surface from here on (a lumen's cut ends as walls).
  std::vector<Vec3> capped_vertices;
  if (options.cap_holes && topo.open > 0) {
    capped_vertices = W;
    const std::vector<Tri> caps = detail::capHoles(topo.tris, capped_vertices, &report.holes);
    report.cap_triangles = caps.size();
    std::vector<Tri> tris = std::move(topo.tris);
    tris.insert(tris.end(), caps.begin(), caps.end());
    topo = detail::analyseEdges(std::move(tris), capped_vertices, orient);
  }
  const std::vector<Vec3>& V = capped_vertices.empty() ? W : capped_vertices;
  report.open_edges = topo.open;
  report.non_manifold_edges = topo.non_manifold;
  report.misoriented_edges = topo.misoriented;
  impl->closed = topo.defects() == 0;
  impl->sign = detail::decideSign(options.surface, impl->closed);

  impl->triangles = std::move(topo.tris);
  impl->vertices = detail::keepUsedVertices(impl->triangles, V);
  impl->fitBox();
  std::vector<std::array<int, 3>> neighbour = std::move(topo.neighbour);
  impl->mesh_vertices = impl->vertices.size();
  impl->mesh_triangles = impl->triangles.size();
  if (impl->sign == MeshSign::kWindingNumber) {
    std::vector<Tri> caps = detail::capHoles(impl->triangles, impl->vertices, &report.holes);
    report.cap_triangles = caps.size();
    impl->triangles.insert(impl->triangles.end(), caps.begin(), caps.end());
    neighbour.resize(impl->triangles.size(), {-1, -1, -1});
  }

  impl->buildFaceNormals();
  if (impl->sign == MeshSign::kPseudonormal) impl->markSplitFans(neighbour);
  impl->buildEdgePseudonormals(neighbour);
  impl->bvh = detail::TriangleBvh(impl->vertices, impl->triangles);
  if (impl->sign == MeshSign::kPseudonormal) {
    const Vec3 far = impl->box.max + Vec3::Constant(impl->diagonal);
    impl->winding_agrees = impl->nearest(far).distance > 0.0;
  }
  impl_ = std::move(impl);
}

MeshObstacle::MeshObstacle(std::unique_ptr<const Impl> impl) : impl_(std::move(impl)) {}

MeshObstacle::~MeshObstacle() = default;

namespace {
// Bump when Impl, TriangleBvh or how the constructor computes them changes.
constexpr char kMeshMagic[8] = {'C', 'N', 'L', 'M', 'E', 'S', 'H', '1'};
constexpr std::size_t kMeshHeader = sizeof kMeshMagic + sizeof(std::uint64_t);
}  // namespace

std::string MeshObstacle::serialize() const {
  // Sized once (a million-triangle mesh is a 200 MB record; grown by
  // appends it would be copied several times over).
  const Impl& m = *impl_;
  const auto writeMesh = [&m](detail::ByteWriter& w) {
    w.pod(static_cast<std::int32_t>(m.kind));
    w.vec(m.vertices);
    w.vec(m.triangles);
    w.pod(static_cast<std::uint64_t>(m.mesh_vertices));
    w.pod(static_cast<std::uint64_t>(m.mesh_triangles));
    w.vec(m.face_normal);
    w.vec(m.edge_pn);
    w.vec(m.vertex_pn);
    w.vec(m.sliver_face);
    w.vec(m.sliver_edge);
    w.vec(m.sliver_vertex);
    w.pod(static_cast<std::uint8_t>(m.closed));
    w.pod(static_cast<std::int32_t>(m.sign));
    w.pod(m.topology);
    w.pod(m.box);
    w.pod(m.diagonal);
    m.bvh.write(w);
    w.pod(static_cast<std::uint8_t>(m.winding_agrees));
  };
  detail::ByteWriter count(true);
  writeMesh(count);
  detail::ByteWriter w;
  w.reserve(kMeshHeader + count.size());
  w.bytes().assign(kMeshHeader, '\0');
  writeMesh(w);
  std::string& out = w.bytes();
  const std::uint64_t sum = hashBytes(out.data() + kMeshHeader, out.size() - kMeshHeader);
  std::memcpy(out.data(), kMeshMagic, sizeof kMeshMagic);
  std::memcpy(out.data() + sizeof kMeshMagic, &sum, sizeof sum);
  return std::move(out);
}

std::shared_ptr<MeshObstacle> MeshObstacle::deserialize(const std::string& bytes) {
  return deserialize(bytes.data(), bytes.size());
}

std::shared_ptr<MeshObstacle> MeshObstacle::deserialize(const char* data, std::size_t size) {
  if (size < kMeshHeader || std::memcmp(data, kMeshMagic, sizeof kMeshMagic) != 0) return nullptr;
  std::uint64_t sum = 0;
  std::memcpy(&sum, data + sizeof kMeshMagic, sizeof sum);
  if (sum != hashBytes(data + kMeshHeader, size - kMeshHeader)) return nullptr;
  detail::ByteReader r(data + kMeshHeader, size - kMeshHeader);
  auto m = std::make_unique<Impl>();
  std::int32_t kind = 0, sign = 0;
  std::uint64_t mesh_vertices = 0, mesh_triangles = 0;
  std::uint8_t closed = 0, winding_agrees = 0;
  r.pod(kind);
  r.vec(m->vertices);
  r.vec(m->triangles);
  r.pod(mesh_vertices);
  r.pod(mesh_triangles);
  r.vec(m->face_normal);
  r.vec(m->edge_pn);
  r.vec(m->vertex_pn);
  r.vec(m->sliver_face);
  r.vec(m->sliver_edge);
  r.vec(m->sliver_vertex);
  r.pod(closed);
  r.pod(sign);
  r.pod(m->topology);
  r.pod(m->box);
  r.pod(m->diagonal);
  if (!r.ok() || !m->bvh.read(r, m->triangles.size())) return nullptr;
  r.pod(winding_agrees);
  if (!r.atEnd()) return nullptr;
  const std::size_t nv = m->vertices.size(), nt = m->triangles.size();
  if (nt == 0 || nv == 0 || mesh_vertices > nv || mesh_triangles > nt ||
      m->face_normal.size() != nt || m->edge_pn.size() != nt || m->sliver_face.size() != nt ||
      m->sliver_edge.size() != nt || m->vertex_pn.size() != nv || m->sliver_vertex.size() != nv ||
      (kind != static_cast<std::int32_t>(ObstacleKind::kMesh) &&
       kind != static_cast<std::int32_t>(ObstacleKind::kTetMesh)) ||
      sign < 0 || sign > static_cast<std::int32_t>(MeshSign::kUnsigned))
    return nullptr;
  for (const Tri& t : m->triangles)
    for (int v : t)
      if (v < 0 || static_cast<std::size_t>(v) >= nv) return nullptr;
  m->kind = static_cast<ObstacleKind>(kind);
  m->sign = static_cast<MeshSign>(sign);
  m->mesh_vertices = static_cast<std::size_t>(mesh_vertices);
  m->mesh_triangles = static_cast<std::size_t>(mesh_triangles);
  m->closed = closed != 0;
  m->winding_agrees = winding_agrees != 0;
  return std::shared_ptr<MeshObstacle>(new MeshObstacle(std::move(m)));
}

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

ObstacleKind MeshObstacle::kind() const { return impl_->kind; }
bool MeshObstacle::closed() const { return impl_->closed; }
MeshSign MeshObstacle::sign() const { return impl_->sign; }
const MeshTopology& MeshObstacle::topology() const { return impl_->topology; }
std::size_t MeshObstacle::triangleCount() const { return impl_->mesh_triangles; }
std::size_t MeshObstacle::vertexCount() const { return impl_->mesh_vertices; }

std::string MeshObstacle::describe() const {
  return detail::describeTopology(impl_->closed, impl_->sign, impl_->topology);
}

}  // namespace cannula::geometry
