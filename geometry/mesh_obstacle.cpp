#include "cannula/geometry/mesh_obstacle.h"

#include "triangle_distance.h"

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/narrowphase/distance.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <unordered_map>

namespace cannula::geometry {

namespace {

using Vec3 = Eigen::Vector3d;
using Tri = std::array<int, 3>;
using detail::closestOnTriangle;
using detail::Feature;
using detail::TrianglePoint;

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

// A directed edge of face `face` (from corner k to k+1), keyed by its
// undirected vertex pair; sorted by key, then face, uses of one edge are adjacent.
struct EdgeUse {
  std::uint64_t key;
  int face;
  int k;
};

template <typename Tris>
std::vector<EdgeUse> sortedEdgeUses(const Tris& tris) {
  std::vector<EdgeUse> uses;
  uses.reserve(3 * tris.size());
  for (std::size_t f = 0; f < tris.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      const auto u = static_cast<std::uint64_t>(tris[f][k]);
      const auto v = static_cast<std::uint64_t>(tris[f][(k + 1) % 3]);
      uses.push_back({std::min(u, v) << 32 | std::max(u, v), static_cast<int>(f), k});
    }
  std::sort(uses.begin(), uses.end(), [](const EdgeUse& x, const EdgeUse& y) {
    return x.key < y.key || (x.key == y.key && x.face < y.face);
  });
  return uses;
}

}  // namespace

struct MeshObstacle::Impl {
  std::string type;
  std::vector<Vec3> vertices;
  std::vector<Tri> triangles;
  std::vector<Vec3> face_normal;              // unit
  std::vector<std::array<Vec3, 3>> edge_pn;   // edge k: corner k to k+1
  std::vector<Vec3> vertex_pn;                // angle weighted
  bool closed = false;
  Aabb box;
  std::shared_ptr<fcl::BVHModel<fcl::OBBRSSd>> model;
  std::shared_ptr<fcl::Sphered> point = std::make_shared<fcl::Sphered>(0.0);

  struct Nearest {
    Vec3 point;
    double distance;  // signed when closed
    Vec3 normal;      // the feature's pseudonormal (closed) or face normal
  };

  Nearest nearest(const Vec3& p) const {
    int tri = -1;
    {
      // Request and result are local: FCL results only ever decrease, so a
      // reused result would keep an older, smaller distance. Nearest points
      // are not requested: with them FCL leaves the distance uninitialised
      // when the point touches a triangle; the triangle index is enough.
      fcl::DistanceRequestd request;
      request.enable_nearest_points = false;
      request.rel_err = 0.0;
      request.abs_err = 0.0;
      fcl::DistanceResultd result;
      fcl::Transform3d X_WP = fcl::Transform3d::Identity();
      X_WP.translation() = p;
      fcl::distance(model.get(), fcl::Transform3d::Identity(), point.get(), X_WP, request, result);
      tri = result.b1;
    }
    if (tri >= 0 && tri < static_cast<int>(triangles.size())) return onTriangle(p, tri);
    {
      // Not expected from FCL; answer correctly anyway.
      double best_d2 = std::numeric_limits<double>::infinity();
      for (std::size_t f = 0; f < triangles.size(); ++f) {
        const Tri& t = triangles[f];
        const TrianglePoint c = closestOnTriangle(p, vertices[t[0]], vertices[t[1]], vertices[t[2]]);
        const double d2 = (p - c.point).squaredNorm();
        if (d2 < best_d2) best_d2 = d2, tri = static_cast<int>(f);
      }
    }
    return onTriangle(p, tri);
  }

  // The nearest point of triangle `tri` to p, and the distance signed by
  // that feature's pseudonormal (closed meshes).
  Nearest onTriangle(const Vec3& p, int tri) const {
    const Tri& t = triangles[tri];
    const TrianglePoint best = closestOnTriangle(p, vertices[t[0]], vertices[t[1]], vertices[t[2]]);
    Nearest out;
    out.point = best.point;
    out.distance = (p - best.point).norm();
    if (!closed) {
      out.normal = face_normal[tri];
      return out;
    }
    switch (best.feature) {
      case Feature::kFace: out.normal = face_normal[tri]; break;
      case Feature::kEdge: out.normal = edge_pn[tri][best.index]; break;
      case Feature::kVertex: out.normal = vertex_pn[triangles[tri][best.index]]; break;
    }
    if ((p - best.point).dot(out.normal) < 0.0) out.distance = -out.distance;
    return out;
  }
};

MeshObstacle::MeshObstacle(const TriangleMesh& mesh_W, MeshObstacleOptions options) {
  auto impl = std::make_unique<Impl>();
  impl->type = options.type;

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

  // Drop triangles with a repeated vertex or (relatively) zero area: their
  // normal is undefined, and their points lie on their neighbours' edges.
  std::vector<Tri> tris;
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
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
    const Vec3 &a = welded[t[0]], &b = welded[t[1]], &c = welded[t[2]];
    const double longest2 =
        std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    if (!((b - a).cross(c - a).norm() > 1e-12 * longest2)) continue;
    tris.push_back(t);
  }
  if (tris.empty()) throw std::invalid_argument("no triangle of non-zero area");

  // Keep only used vertices.
  std::vector<int> remap(welded.size(), -1);
  for (Tri& t : tris)
    for (int& i : t) {
      if (remap[i] < 0) {
        remap[i] = static_cast<int>(impl->vertices.size());
        impl->vertices.push_back(welded[i]);
      }
      i = remap[i];
    }

  // Edge adjacency: sort directed edges by their undirected key.
  const std::size_t nf = tris.size();
  std::vector<EdgeUse> uses = sortedEdgeUses(tris);
  std::vector<std::array<int, 3>> neighbour(nf, {-1, -1, -1});
  bool manifold = true;
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i;
    while (j < uses.size() && uses[j].key == uses[i].key) ++j;
    if (j - i == 2) {
      neighbour[uses[i].face][uses[i].k] = uses[i + 1].face;
      neighbour[uses[i + 1].face][uses[i + 1].k] = uses[i].face;
    } else {
      manifold = false;
    }
    i = j;
  }
  // Does face g traverse the edge (u -> v) in the same direction?
  auto sameDirection = [&](int g, int u, int v) {
    for (int k = 0; k < 3; ++k)
      if (tris[g][k] == u && tris[g][(k + 1) % 3] == v) return true;
    return false;
  };

  bool consistent = manifold;
  if (manifold && options.orient_outward) {
    // Orient each component consistently, then outward by its volume.
    std::vector<int> flip(nf, -1);
    std::vector<int> stack;
    for (std::size_t seed = 0; seed < nf && consistent; ++seed) {
      if (flip[seed] >= 0) continue;
      std::vector<int> component;
      flip[seed] = 0;
      stack.push_back(static_cast<int>(seed));
      while (!stack.empty() && consistent) {
        const int f = stack.back();
        stack.pop_back();
        component.push_back(f);
        for (int k = 0; k < 3; ++k) {
          const int g = neighbour[f][k];
          const int u = tris[f][k], v = tris[f][(k + 1) % 3];
          // Opposite directions (as given) agree; flips compose.
          const int want = flip[f] ^ (sameDirection(g, u, v) ? 1 : 0);
          if (flip[g] < 0) {
            flip[g] = want;
            stack.push_back(g);
          } else if (flip[g] != want) {
            consistent = false;  // not orientable
            break;
          }
        }
      }
      if (!consistent) break;
      double volume = 0.0;
      for (int f : component) {
        if (flip[f]) std::swap(tris[f][1], tris[f][2]);
        const Vec3 &a = impl->vertices[tris[f][0]], &b = impl->vertices[tris[f][1]],
                   &c = impl->vertices[tris[f][2]];
        volume += a.dot(b.cross(c));
      }
      if (volume < 0)
        for (int f : component) std::swap(tris[f][1], tris[f][2]);
    }
    if (!consistent) {
      // Undo nothing: an unorientable mesh is a surface, whatever its order.
    }
    // Neighbour slots follow corner order, which the swaps changed: rebuild.
    if (consistent) {
      for (std::size_t f = 0; f < nf; ++f) neighbour[f] = {-1, -1, -1};
      uses = sortedEdgeUses(tris);
      for (std::size_t i = 0; i + 1 < uses.size(); i += 2) {
        neighbour[uses[i].face][uses[i].k] = uses[i + 1].face;
        neighbour[uses[i + 1].face][uses[i + 1].k] = uses[i].face;
      }
    }
  }
  if (consistent) {
    for (std::size_t f = 0; f < nf && consistent; ++f)
      for (int k = 0; k < 3; ++k)
        if (sameDirection(neighbour[f][k], tris[f][k], tris[f][(k + 1) % 3])) {
          consistent = false;
          break;
        }
  }
  impl->closed = manifold && consistent;
  impl->triangles = std::move(tris);

  // Pseudonormals.
  const auto& V = impl->vertices;
  const auto& T = impl->triangles;
  impl->face_normal.resize(nf);
  impl->vertex_pn.assign(V.size(), Vec3::Zero());
  for (std::size_t f = 0; f < nf; ++f) {
    const Vec3 &a = V[T[f][0]], &b = V[T[f][1]], &c = V[T[f][2]];
    const Vec3 n = (b - a).cross(c - a).normalized();
    impl->face_normal[f] = n;
    impl->vertex_pn[T[f][0]] += cornerAngle(a, b, c) * n;
    impl->vertex_pn[T[f][1]] += cornerAngle(b, c, a) * n;
    impl->vertex_pn[T[f][2]] += cornerAngle(c, a, b) * n;
  }
  impl->edge_pn.resize(nf);
  for (std::size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const int g = neighbour[f][k];
      impl->edge_pn[f][k] = impl->face_normal[f] + (g >= 0 ? impl->face_normal[g] : Vec3::Zero());
    }

  impl->box.min = impl->box.max = V.front();
  for (const Vec3& v : V) {
    impl->box.min = impl->box.min.cwiseMin(v);
    impl->box.max = impl->box.max.cwiseMax(v);
  }

  // One BVH, built once.
  impl->model = std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>();
  std::vector<fcl::Triangle> fcl_tris;
  fcl_tris.reserve(nf);
  for (const Tri& t : T) fcl_tris.emplace_back(t[0], t[1], t[2]);
  impl->model->beginModel(static_cast<int>(nf), static_cast<int>(V.size()));
  impl->model->addSubModel(V, fcl_tris);
  impl->model->endModel();
  impl->model->computeLocalAABB();

  impl_ = std::move(impl);
}

MeshObstacle::~MeshObstacle() = default;

double MeshObstacle::signedDistance(const Eigen::Vector3d& p_W) const {
  return impl_->nearest(p_W).distance;
}

DistanceResult MeshObstacle::distance(const Eigen::Vector3d& p_W) const {
  const Impl::Nearest n = impl_->nearest(p_W);
  DistanceResult result;
  result.distance = n.distance;
  result.nearest_W = n.point;
  result.has_nearest = true;
  const Vec3 offset = p_W - n.point;
  const double norm = offset.norm();
  if (norm > 0.0) {
    result.gradient_W = (n.distance < 0 ? -1.0 : 1.0) * offset / norm;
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

Aabb MeshObstacle::bounds() const { return impl_->box; }

std::optional<TriangleMesh> MeshObstacle::boundaryMesh() const {
  TriangleMesh mesh;
  mesh.vertices = impl_->vertices;
  mesh.triangles = impl_->triangles;
  return mesh;
}

std::string MeshObstacle::type() const { return impl_->type; }
bool MeshObstacle::closed() const { return impl_->closed; }
std::size_t MeshObstacle::triangleCount() const { return impl_->triangles.size(); }
std::size_t MeshObstacle::vertexCount() const { return impl_->vertices.size(); }

}  // namespace cannula::geometry
