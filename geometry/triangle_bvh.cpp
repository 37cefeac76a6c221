#include "triangle_bvh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace cannula::geometry::detail {

namespace {

using Vec3 = Eigen::Vector3d;
constexpr int kLeafSize = 4;
constexpr int kStackSize = 128;  // the tree's depth is about log2(n / 4) + 1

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
    const Corners& k = corners_[static_cast<std::size_t>(f)];
    centroid[static_cast<std::size_t>(f)] = (k.a + k.b + k.c) / 3.0;
  }
  std::vector<int> order(triangles.size());
  for (int f = 0; f < n; ++f) order[static_cast<std::size_t>(f)] = f;
  nodes_.reserve(2 * triangles.size() / kLeafSize + 2);
  expansion_.reserve(nodes_.capacity());
  // Corners in tree order: the build permutes `order`; copy afterwards.
  const std::vector<Corners> given = corners_;
  build(order, 0, n, centroid);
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

TriangleBvh::Nearest TriangleBvh::nearest(const Vec3& p) const {
  Nearest best;
  if (nodes_.empty()) return best;
  struct Entry {
    int node;
    double d2;
  };
  Entry stack[kStackSize];
  int top = 0;
  stack[top++] = {0, boxDistance2(p, nodes_[0].lo, nodes_[0].hi)};
  while (top > 0) {
    const Entry e = stack[--top];
    if (!(e.d2 < best.distance2)) continue;
    const Node& node = nodes_[static_cast<std::size_t>(e.node)];
    if (node.count > 0) {
      for (int i = node.first; i < node.first + node.count; ++i) {
        const Corners& k = corners_[static_cast<std::size_t>(i)];
        const TrianglePoint c = closestOnTriangle(p, k.a, k.b, k.c);
        const double d2 = (p - c.point).squaredNorm();
        if (d2 < best.distance2) {
          best.distance2 = d2;
          best.point = c;
          best.triangle = id_[static_cast<std::size_t>(i)];
        }
      }
      continue;
    }
    const int left = e.node + 1, right = node.first;
    const Node &l = nodes_[static_cast<std::size_t>(left)],
               &r = nodes_[static_cast<std::size_t>(right)];
    const double dl = boxDistance2(p, l.lo, l.hi), dr = boxDistance2(p, r.lo, r.hi);
    // The nearer child is popped first; the depth bounds the stack.
    if (dl < dr) {
      if (dr < best.distance2) stack[top++] = {right, dr};
      if (dl < best.distance2) stack[top++] = {left, dl};
    } else {
      if (dl < best.distance2) stack[top++] = {left, dl};
      if (dr < best.distance2) stack[top++] = {right, dr};
    }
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
  return total / (4.0 * M_PI);
}

}  // namespace cannula::geometry::detail
