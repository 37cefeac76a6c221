#include "triangle_bvh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "cannula/core/math.h"

namespace cannula::geometry::detail {

namespace {

using Vec3 = Eigen::Vector3d;
constexpr int kLeafSize = 8;
constexpr int kStackSize = 128;  // the tree's depth is about log2(n / 8) + 1

double boxDistance2(const Vec3& p, const Vec3& lo, const Vec3& hi) {
  const Vec3 below = (lo - p).cwiseMax(0.0), above = (p - hi).cwiseMax(0.0);
  return (below + above).squaredNorm();
}

}  // namespace

TriangleBvh::TriangleBvh(const std::vector<Vec3>& vertices, const std::vector<Tri>& triangles) {
  if (triangles.empty()) return;
  const int n = static_cast<int>(triangles.size());
  std::vector<Vec3> centroid(triangles.size());
  corners_.resize(triangles.size());
  for (int f = 0; f < n; ++f) {
    const Tri& t = triangles[static_cast<std::size_t>(f)];
    corners_[static_cast<std::size_t>(f)] = {vertices[static_cast<std::size_t>(t[0])],
                                             vertices[static_cast<std::size_t>(t[1])],
                                             vertices[static_cast<std::size_t>(t[2])]};
    Corners& k = corners_[static_cast<std::size_t>(f)];
    centroid[static_cast<std::size_t>(f)] = (k.a + k.b + k.c) / 3.0;
    const Vec3 n = (k.b - k.a).cross(k.c - k.a);
    const double longest2 =
        std::max({(k.b - k.a).squaredNorm(), (k.c - k.a).squaredNorm(), (k.c - k.b).squaredNorm()});
    if (n.squaredNorm() >= 1e-6 * longest2 * longest2 && std::isfinite(n.squaredNorm())) {
      k.normal = n.normalized();
      k.offset = k.normal.dot(k.a);
    }
  }
  std::vector<int> order(triangles.size());
  for (int f = 0; f < n; ++f) order[static_cast<std::size_t>(f)] = f;
  nodes_.reserve(2 * triangles.size() / kLeafSize + 2);
  expansion_.reserve(nodes_.capacity());
  // Corners in tree order: the build permutes `order`; copy afterwards.
  const std::vector<Corners> given = corners_;
  build(order, 0, n, centroid);
  root_lo_ = nodes_[0].lo;
  root_hi_ = nodes_[0].hi;
  near_.reserve(nodes_.size() / 2 + 1);
  if (nodes_[0].count == 0) buildNear(0);
  id_ = order;
  for (int i = 0; i < n; ++i)
    corners_[static_cast<std::size_t>(i)] =
        given[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])];
  // Leaf expansions were computed from `given` through `order`; nothing else
  // refers to the constructor's order.
}

int TriangleBvh::build(std::vector<int>& order, int begin, int end,
                       const std::vector<Vec3>& centroid) {
  const int index = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  expansion_.emplace_back();
  auto corner = [&](int i) -> const Corners& {
    return corners_[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])];
  };
  if (end - begin <= kLeafSize) {
    Node node;
    node.first = begin;
    node.count = end - begin;
    node.lo = node.hi = corner(begin).a;
    Expansion e;
    Vec3 weighted = Vec3::Zero(), plain = Vec3::Zero();
    for (int i = begin; i < end; ++i) {
      const Corners& k = corner(i);
      for (const Vec3* v : {&k.a, &k.b, &k.c}) {
        node.lo = node.lo.cwiseMin(*v);
        node.hi = node.hi.cwiseMax(*v);
      }
      const double area = 0.5 * (k.b - k.a).cross(k.c - k.a).norm();
      const Vec3 c = (k.a + k.b + k.c) / 3.0;
      weighted += area * c;
      plain += c;
      e.area += area;
    }
    e.centre = e.area > 0 ? Vec3(weighted / e.area) : Vec3(plain / (end - begin));
    for (int i = begin; i < end; ++i) {
      const Corners& k = corner(i);
      const Vec3 an = 0.5 * (k.b - k.a).cross(k.c - k.a);  // area times unit normal
      const Vec3 c = (k.a + k.b + k.c) / 3.0, offset = c - e.centre;
      e.normal += an;
      e.moment += an * offset.transpose();
      // A triangle's second moment about its centroid: the corners' over 12.
      Eigen::Matrix3d spread = offset * offset.transpose();
      for (const Vec3* v : {&k.a, &k.b, &k.c}) spread += (*v - c) * (*v - c).transpose() / 12.0;
      for (int a = 0; a < 3; ++a) e.second[static_cast<std::size_t>(a)] += an[a] * spread;
      for (const Vec3* v : {&k.a, &k.b, &k.c})
        e.radius = std::max(e.radius, (*v - e.centre).norm());
    }
    nodes_[static_cast<std::size_t>(index)] = node;
    expansion_[static_cast<std::size_t>(index)] = e;
    return index;
  }
  Vec3 lo = centroid[static_cast<std::size_t>(order[static_cast<std::size_t>(begin)])], hi = lo;
  for (int i = begin; i < end; ++i) {
    const Vec3& c = centroid[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])];
    lo = lo.cwiseMin(c);
    hi = hi.cwiseMax(c);
  }
  int axis = 0;
  (hi - lo).maxCoeff(&axis);
  const int mid = begin + (end - begin) / 2;
  std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                   [&](int x, int y) {
                     return centroid[static_cast<std::size_t>(x)][axis] <
                            centroid[static_cast<std::size_t>(y)][axis];
                   });
  const int left = build(order, begin, mid, centroid);
  const int right = build(order, mid, end, centroid);
  Node node;
  node.first = right;
  node.count = 0;
  const Node &l = nodes_[static_cast<std::size_t>(left)],
             &r = nodes_[static_cast<std::size_t>(right)];
  node.lo = l.lo.cwiseMin(r.lo);
  node.hi = l.hi.cwiseMax(r.hi);
  // Expansions about the parent's centroid: moments shift by N (c - centre)^T.
  const Expansion &el = expansion_[static_cast<std::size_t>(left)],
                  &er = expansion_[static_cast<std::size_t>(right)];
  Expansion e;
  e.area = el.area + er.area;
  e.centre = e.area > 0 ? Vec3((el.area * el.centre + er.area * er.centre) / e.area)
                        : Vec3(0.5 * (el.centre + er.centre));
  e.normal = el.normal + er.normal;
  for (const Expansion* child : {&el, &er}) {
    // Shifted from the child's centroid to the parent's by delta.
    const Vec3 delta = child->centre - e.centre;
    e.moment += child->moment + child->normal * delta.transpose();
    for (int a = 0; a < 3; ++a) {
      const Vec3 m = child->moment.row(a).transpose();
      e.second[static_cast<std::size_t>(a)] += child->second[static_cast<std::size_t>(a)] +
                                               m * delta.transpose() + delta * m.transpose() +
                                               child->normal[a] * delta * delta.transpose();
    }
  }
  e.radius = std::max((el.centre - e.centre).norm() + el.radius,
                      (er.centre - e.centre).norm() + er.radius);
  nodes_[static_cast<std::size_t>(index)] = node;
  expansion_[static_cast<std::size_t>(index)] = e;
  return index;
}

std::int32_t TriangleBvh::buildNear(int node) {
  const auto index = static_cast<std::int32_t>(near_.size());
  near_.emplace_back();
  const int children[2] = {node + 1, nodes_[static_cast<std::size_t>(node)].first};
  NearNode out{};
  for (int k = 0; k < 2; ++k) {
    const Node& c = nodes_[static_cast<std::size_t>(children[k])];
    for (int a = 0; a < 3; ++a) {
      // Rounded outward: the float box contains the double one.
      const auto lo = static_cast<float>(c.lo[a]), hi = static_cast<float>(c.hi[a]);
      out.lo[k][a] = static_cast<double>(lo) > c.lo[a] ? std::nextafter(lo, -INFINITY) : lo;
      out.hi[k][a] = static_cast<double>(hi) < c.hi[a] ? std::nextafter(hi, INFINITY) : hi;
    }
    if (c.count > 0) {
      out.child[k] = ~c.first;
      out.count[k] = static_cast<std::uint8_t>(c.count);
    } else {
      out.child[k] = buildNear(children[k]);
    }
  }
  near_[static_cast<std::size_t>(index)] = out;
  return index;
}

void TriangleBvh::write(ByteWriter& out) const {
  out.vec(near_);
  out.pod(root_lo_);
  out.pod(root_hi_);
  out.vec(nodes_);
  out.vec(expansion_);
  out.vec(corners_);
  out.vec(id_);
}

bool TriangleBvh::read(ByteReader& in, std::size_t triangles) {
  if (!in.vec(near_) || !in.pod(root_lo_) || !in.pod(root_hi_) || !in.vec(nodes_) ||
      !in.vec(expansion_) || !in.vec(corners_) || !in.vec(id_))
    return false;
  const auto n = static_cast<long long>(triangles);
  if (corners_.size() != triangles || id_.size() != triangles ||
      expansion_.size() != nodes_.size() || (triangles > 0) != !nodes_.empty())
    return false;
  for (int id : id_)
    if (id < 0 || id >= n) return false;
  const auto nodes = static_cast<long long>(nodes_.size());
  for (long long i = 0; i < nodes; ++i) {
    const Node& node = nodes_[static_cast<std::size_t>(i)];
    if (node.count > 0) {
      if (node.first < 0 || node.count > n || node.first > n - node.count) return false;
    } else if (node.count < 0 || i + 1 >= nodes || node.first <= i + 1 || node.first >= nodes) {
      return false;
    }
  }
  const auto near = static_cast<long long>(near_.size());
  if ((nodes > 0 && nodes_[0].count == 0) != (near > 0)) return false;
  for (long long i = 0; i < near; ++i)
    for (int k = 0; k < 2; ++k) {
      const NearNode& node = near_[static_cast<std::size_t>(i)];
      const long long c = node.child[k];
      if (c >= 0 ? (c <= i || c >= near) : (~c > n - node.count[k] || node.count[k] == 0))
        return false;
    }
  return true;
}

TriangleBvh::Nearest TriangleBvh::nearest(const Vec3& p, double max_distance2) const {
  Nearest best;
  if (nodes_.empty()) return best;
  // Every comparison below is strict against the best so far, so starting
  // from the bound finds the same triangle as an unbounded search whenever
  // one lies below it (the nodes and triangles skipped are all at least
  // that far), and none otherwise.
  if (max_distance2 < best.distance2) best.distance2 = max_distance2;
  // A leaf's triangles; the plane bound |n . p - offset| skips most of
  // them cheaply (its rounding, about 1e-12 of the triangle's size, is far
  // below what the distance itself carries).
  auto leaf = [&](int first, int count) {
    for (int i = first; i < first + count; ++i) {
      const Corners& k = corners_[static_cast<std::size_t>(i)];
      const double plane = k.normal.dot(p) - k.offset;
      if (!(plane * plane < best.distance2)) continue;
      const TrianglePoint c = closestOnTriangle(p, k.a, k.b, k.c);
      const double d2 = (p - c.point).squaredNorm();
      if (d2 < best.distance2) {
        best.distance2 = d2;
        best.point = c;
        best.triangle = id_[static_cast<std::size_t>(i)];
      }
    }
  };
  if (nodes_[0].count > 0) {
    leaf(nodes_[0].first, nodes_[0].count);
    return best;
  }
  if (!(boxDistance2(p, root_lo_, root_hi_) < best.distance2)) return best;
  struct Entry {
    std::int32_t ref;  // as NearNode::child
    std::int32_t count;
    double d2;
  };
  Entry stack[kStackSize];
  int top = 0;
  stack[top++] = {0, 0, 0.0};
  while (top > 0) {
    const Entry e = stack[--top];
    if (!(e.d2 < best.distance2)) continue;
    if (e.ref < 0) {
      leaf(~e.ref, e.count);
      continue;
    }
    const NearNode& node = near_[static_cast<std::size_t>(e.ref)];
    double d[2];
    for (int k = 0; k < 2; ++k) {
      double sum = 0.0;
      for (int a = 0; a < 3; ++a) {
        const double below = static_cast<double>(node.lo[k][a]) - p[a];
        const double above = p[a] - static_cast<double>(node.hi[k][a]);
        const double out = below > 0 ? below : above > 0 ? above : 0.0;
        sum += out * out;
      }
      d[k] = sum;
    }
    // The nearer child is popped first; the depth bounds the stack.
    const int first = d[0] < d[1] ? 1 : 0;
    for (int k : {first, 1 - first})
      if (d[k] < best.distance2) stack[top++] = {node.child[k], node.count[k], d[k]};
  }
  return best;
}

double TriangleBvh::windingNumber(const Vec3& p, double beta) const {
  if (nodes_.empty()) return 0.0;
  double total = 0.0;  // solid angle
  int stack[kStackSize];
  int top = 0;
  stack[top++] = 0;
  const double beta2 = beta > 0 ? beta * beta : INFINITY;
  while (top > 0) {
    const int index = stack[--top];
    const Node& node = nodes_[static_cast<std::size_t>(index)];
    const Expansion& e = expansion_[static_cast<std::size_t>(index)];
    const Vec3 r = e.centre - p;
    const double r2 = r.squaredNorm();
    if (r2 > beta2 * e.radius * e.radius) {
      // 4 pi times Barill et al.'s three terms: the gradient, Hessian and
      // third derivatives of G = -1 / (4 pi |x - p|) at the centroid
      // contracted with the normal's integrals.
      const double inv2 = 1.0 / r2, inv = std::sqrt(inv2);
      const double inv3 = inv * inv2, inv5 = inv3 * inv2, inv7 = inv5 * inv2;
      double a = 0.0, b = 0.0, c = 0.0;
      for (int i = 0; i < 3; ++i) {
        const Eigen::Matrix3d& S = e.second[static_cast<std::size_t>(i)];
        const Vec3 Sr = S * r;
        a += Sr[i];
        b += r[i] * S.trace();
        c += r[i] * r.dot(Sr);
      }
      total += inv3 * (r.dot(e.normal) + e.moment.trace()) - 3.0 * inv5 * r.dot(e.moment * r) -
               1.5 * inv5 * (2.0 * a + b) + 7.5 * inv7 * c;
      continue;
    }
    if (node.count > 0) {
      for (int i = node.first; i < node.first + node.count; ++i) {
        const Corners& k = corners_[static_cast<std::size_t>(i)];
        total += solidAngle(p, k.a, k.b, k.c);
      }
      continue;
    }
    stack[top++] = node.first;
    stack[top++] = index + 1;
  }
  return total / (2.0 * kTwoPi);
}

}  // namespace cannula::geometry::detail
