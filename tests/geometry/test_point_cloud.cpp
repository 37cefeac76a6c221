// Point cloud obstacles (`"type": "points"`): the k-d tree's signed distance
// against brute force over every ball outside; inside, the exact depth
// against a brute-force enumeration of every boundary feature (sphere,
// circle, triple point of every ball, no tree, no pruning) and against dense
// samples of the exposed spheres; continuity, the Lipschitz bound, the
// gradient's sign and free_inside; the PLY and XYZ readers (every PLY
// encoding, elements before and after the vertices, extra properties) and
// their refusals.
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <cstring>
#include <random>

#include "cannula/core/error.h"
#include "cannula/geometry/complement_obstacle.h"
#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/point_cloud.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

using Vec3 = Eigen::Vector3d;
using test::TriangleMesh;

std::vector<Vec3> randomPoints(std::size_t n, unsigned seed, double extent) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-extent, extent);
  std::vector<Vec3> points(n);
  for (Vec3& p : points) p = Vec3(u(rng), u(rng), u(rng));
  return points;
}

double bruteForce(const std::vector<Vec3>& points, double r, const Vec3& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const Vec3& c : points) best = std::min(best, (p - c).norm());
  return best - r;
}

TEST(PointCloud, SignedDistanceMatchesBruteForceOutside) {
  const std::vector<Vec3> points = randomPoints(2000, 7, 20.0);
  const double r = 0.8;
  const PointCloudObstacle cloud(points, r);
  int outside = 0, inside = 0;
  for (const Vec3& q : randomPoints(5000, 8, 24.0)) {
    const double expected = bruteForce(points, r, q);
    const DistanceResult full = cloud.distance(q);
    ASSERT_TRUE(full.has_nearest && full.has_gradient);
    EXPECT_NEAR(full.gradient_W.norm(), 1.0, 1e-12);
    // The nearest point is on a ball's surface, the distance away.
    const Vec3& c = points[static_cast<std::size_t>(full.primitive_id)];
    EXPECT_NEAR((full.nearest_W - c).norm(), r, 1e-12);
    EXPECT_NEAR((q - full.nearest_W).norm(), std::abs(full.distance), 1e-9);
    if (expected >= 0.0) {
      EXPECT_NEAR(cloud.signedDistance(q), expected, 1e-12) << q.transpose();
      EXPECT_NEAR(full.distance, expected, 1e-12);
      ++outside;
    } else {
      // Inside: at least as deep as the deepest single ball.
      EXPECT_LE(cloud.signedDistance(q), expected + 1e-12);
      EXPECT_DOUBLE_EQ(full.distance, cloud.signedDistance(q));
      ++inside;
    }
  }
  // Points near the balls too: half of each within 1.5 r of a centre.
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-1.5 * r, 1.5 * r);
  for (std::size_t k = 0; k < 2000; ++k) {
    const Vec3 q = points[k] + Vec3(u(rng), u(rng), u(rng));
    const double expected = bruteForce(points, r, q);
    if (expected >= 0.0)
      EXPECT_NEAR(cloud.signedDistance(q), expected, 1e-12);
    else
      EXPECT_LE(cloud.signedDistance(q), expected + 1e-12);
    inside += expected < 0;
  }
  EXPECT_GT(inside, 200);  // the inside was exercised
  EXPECT_GT(outside, 2000);
  const Aabb box = cloud.bounds();
  for (const Vec3& c : points) {
    EXPECT_TRUE((c.array() - r >= box.min.array()).all());
    EXPECT_TRUE((c.array() + r <= box.max.array()).all());
  }
}

// ---- the exact depth inside --------------------------------------------------

// The reference: every candidate boundary point of every ball (the radial
// projection onto each sphere, the point of each intersection circle
// nearest p, every triple point of three spheres), kept when no ball holds
// it strictly (by more than 1e-9 r), the nearest kept one. Written apart
// from the obstacle's search: a 3x3 solve for the triple points, an angle
// for the circle, other arbitrary directions where p is at a centre or on
// an axis (the answer must not depend on them), coordinates relative to the
// first point.
class ReferenceDepth {
 public:
  ReferenceDepth(std::vector<Vec3> points, double r)
      : origin_(points.front()), c_(std::move(points)), r_(r) {
    for (Vec3& c : c_) c -= origin_;
    const std::size_t n = c_.size();
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = i + 1; j < n; ++j)
        for (std::size_t k = j + 1; k < n; ++k) {
          const Vec3 a = c_[j] - c_[i], b = c_[k] - c_[i];
          const Vec3 nrm = a.cross(b);
          if (nrm.norm() <= 1e-9 * a.norm() * b.norm()) continue;  // collinear
          // x . (c_j - c_i) = (|c_j|^2 - |c_i|^2) / 2, likewise for k, and
          // x in the centres' plane: the circumcentre.
          Eigen::Matrix3d M;
          M.row(0) = a.transpose();
          M.row(1) = b.transpose();
          M.row(2) = nrm.transpose();
          const Vec3 rhs(0.5 * (c_[j].squaredNorm() - c_[i].squaredNorm()),
                         0.5 * (c_[k].squaredNorm() - c_[i].squaredNorm()), nrm.dot(c_[i]));
          const Vec3 o = M.fullPivLu().solve(rhs);
          const double t2 = r * r - (o - c_[i]).squaredNorm();
          if (t2 < 0.0) continue;
          for (double sign : {-1.0, 1.0}) {
            const Vec3 x = o + sign * std::sqrt(t2) * nrm.normalized();
            if (validLocal(x)) triples_.push_back(x);
          }
        }
  }

  bool valid(const Vec3& x_W) const { return validLocal(x_W - origin_); }
  bool validLocal(const Vec3& x) const {
    for (const Vec3& c : c_)
      if ((x - c).norm() < r_ * (1.0 - 1e-9)) return false;
    return true;
  }

  // The depth of p (inside) and its nearest boundary point.
  double depth(const Vec3& p_W) const {
    const Vec3 p = p_W - origin_;
    double best = std::numeric_limits<double>::infinity();
    const auto consider = [&](const Vec3& x) {
      const double d = (x - p).norm();
      if (d < best && validLocal(x)) best = d;
    };
    const Vec3 arbitrary = Vec3(1.0, 2.0, 3.0).normalized();
    for (std::size_t i = 0; i < c_.size(); ++i) {
      const Vec3 v = p - c_[i];
      consider(c_[i] + r_ * (v.norm() > 0.0 ? Vec3(v.normalized()) : arbitrary));
      for (std::size_t j = i + 1; j < c_.size(); ++j) {
        const Vec3 a = c_[j] - c_[i];
        const double L = a.norm();
        if (L == 0.0 || L > 2.0 * r_) continue;
        const Vec3 u = a / L;
        const Vec3 m = 0.5 * (c_[i] + c_[j]);
        const double h = std::sqrt(std::max(0.0, r_ * r_ - 0.25 * L * L));
        // An orthonormal basis of the circle's plane, and p's angle in it.
        Vec3 e1 = u.cross(arbitrary);
        if (e1.norm() < 1e-6) e1 = u.cross(Vec3::UnitZ());
        e1.normalize();
        const Vec3 e2 = u.cross(e1);
        const double theta = std::atan2((p - m).dot(e2), (p - m).dot(e1));
        consider(m + h * (std::cos(theta) * e1 + std::sin(theta) * e2));
      }
    }
    for (const Vec3& x : triples_) consider(x);
    return best;
  }

  bool inside(const Vec3& p_W) const {
    for (const Vec3& c : c_)
      if ((p_W - origin_ - c).norm() < r_) return true;
    return false;
  }

 private:
  Vec3 origin_;
  std::vector<Vec3> c_;
  double r_;
  std::vector<Vec3> triples_;
};

// Clouds where the balls overlap heavily: clusters in a small box, a solid
// blob many radii deep (a jittered grid in a ball), exact grids whose
// boundary has points where four to eight spheres meet, and repeated points.
std::vector<std::vector<Vec3>> testClouds(double r) {
  std::vector<std::vector<Vec3>> clouds;
  std::mt19937 rng(21);
  for (int k = 0; k < 12; ++k) {
    const std::size_t n = 5 + static_cast<std::size_t>(k) * 5;  // 5 .. 60
    const double extent = r * (0.8 + 0.15 * k);
    clouds.push_back(randomPoints(n, 100 + static_cast<unsigned>(k), extent));
  }
  {  // two clusters, a repeated point
    std::vector<Vec3> c = randomPoints(20, 31, 1.2 * r);
    for (const Vec3& p : randomPoints(20, 32, 1.0 * r)) c.push_back(p + Vec3(2.5 * r, 0, 0));
    c.push_back(c[3]);
    clouds.push_back(c);
  }
  {  // a solid blob (spacing 0.9 r < 2 r / sqrt 3): depth about 4 r at its
     // centre, where the first search (3 r) is too short
    std::uniform_real_distribution<double> jitter(-0.05 * r, 0.05 * r);
    std::vector<Vec3> c;
    const double h = 0.9 * r;
    for (int x = -4; x <= 4; ++x)
      for (int y = -4; y <= 4; ++y)
        for (int z = -4; z <= 4; ++z) {
          const Vec3 g = h * Vec3(x, y, z);
          if (g.norm() <= 3.5 * r) c.push_back(g + Vec3(jitter(rng), jitter(rng), jitter(rng)));
        }
    clouds.push_back(c);
  }
  return clouds;
}

std::vector<Vec3> exactGrid(int n, double spacing) {
  std::vector<Vec3> c;
  for (int x = 0; x < n; ++x)
    for (int y = 0; y < n; ++y)
      for (int z = 0; z < n; ++z) c.push_back(spacing * Vec3(x, y, z));
  return c;
}

// Probes inside: random ones, every centre, midpoints of close centres.
std::vector<Vec3> insideProbes(const std::vector<Vec3>& c, double r, const ReferenceDepth& ref,
                               unsigned seed, std::size_t random_count) {
  Vec3 lo = c.front(), hi = lo;
  for (const Vec3& p : c) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  std::mt19937 rng(seed);
  std::vector<Vec3> probes;
  std::size_t tries = 0;
  while (probes.size() < random_count && tries++ < 100 * random_count) {
    Vec3 p;
    for (int d = 0; d < 3; ++d)
      p[d] = std::uniform_real_distribution<double>(lo[d] - r, hi[d] + r)(rng);
    if (ref.inside(p)) probes.push_back(p);
  }
  for (std::size_t i = 0; i < c.size(); ++i) {
    probes.push_back(c[i]);
    if (i + 1 < c.size() && (c[i] - c[i + 1]).norm() < 2 * r)
      probes.push_back(0.5 * (c[i] + c[i + 1]));
  }
  return probes;
}

void expectDepthMatchesReference(const std::vector<Vec3>& c, double r, unsigned seed,
                                 std::size_t random_count, int* deep_count) {
  const PointCloudObstacle cloud(c, r);
  const ReferenceDepth ref(c, r);
  for (const Vec3& p : insideProbes(c, r, ref, seed, random_count)) {
    const double expected = ref.depth(p);
    ASSERT_TRUE(std::isfinite(expected));
    const double got = cloud.signedDistance(p);
    EXPECT_NEAR(got, -expected, 1e-9 * std::max(1.0, expected))
        << "p = " << p.transpose() << ", " << c.size() << " points";
    const DistanceResult full = cloud.distance(p);
    EXPECT_EQ(full.distance, got);
    ASSERT_TRUE(full.has_nearest && full.has_gradient);
    // The nearest point: on a ball's sphere (primitive_id), in no ball, the
    // depth away; the gradient points from p to it.
    const Vec3& ci = c[static_cast<std::size_t>(full.primitive_id)];
    EXPECT_NEAR((full.nearest_W - ci).norm(), r, 1e-9 * r);
    EXPECT_TRUE(ref.valid(full.nearest_W));
    EXPECT_NEAR((full.nearest_W - p).norm(), expected, 1e-9 * std::max(1.0, expected));
    EXPECT_NEAR(full.gradient_W.norm(), 1.0, 1e-12);
    // (Up to the rounding of nearest_W, relative to the depth.)
    EXPECT_LT((full.gradient_W - (full.nearest_W - p).normalized()).norm(),
              1e-12 + 1e-14 * (1.0 + p.norm()) / expected);
    if (deep_count != nullptr) *deep_count += expected > 2.0 * r;  // D + r > 3r
  }
}

TEST(PointCloudDepth, MatchesTheBruteForceReferenceOnOverlappingClouds) {
  const double r = 1.0;
  int deep = 0;
  unsigned seed = 200;
  for (const std::vector<Vec3>& c : testClouds(r))
    expectDepthMatchesReference(c, r, seed++, 150, &deep);
  EXPECT_GE(deep, 3);  // the blob's core: beyond the first search's reach
}

// Far from the origin and at another scale: the same answers.
TEST(PointCloudDepth, MatchesTheReferenceAwayFromTheOriginAndAtOtherScales) {
  for (const double r : {0.01, 37.0}) {
    std::vector<Vec3> c = randomPoints(30, 41, 1.5 * r);
    for (Vec3& p : c) p += Vec3(1000.0, -2000.0, 500.0) * r;
    expectDepthMatchesReference(c, r, 42, 150, nullptr);
  }
}

// Exact grids: spacing 1 with radii where the boundary has points on 4
// spheres (face centres, r = sqrt(1/2)), 8 spheres (cube centres,
// r = sqrt(3)/2), inner cavities (r = 0.75: the cube centres are uncovered),
// and tangent neighbours (r = 0.5). Ties at the nearest point everywhere.
TEST(PointCloudDepth, MatchesTheReferenceOnExactGridsWithTies) {
  unsigned seed = 300;
  for (const double r : {std::sqrt(0.5), std::sqrt(3.0) / 2.0, 0.75, 0.5, 0.6}) {
    const std::vector<Vec3> c = exactGrid(4, 1.0);
    expectDepthMatchesReference(c, r, seed++, 100, nullptr);
    // Probes on the symmetry lines and planes: cell centres, edge and face
    // midpoints (as deep as they get, on axes of circles).
    const PointCloudObstacle cloud(c, r);
    const ReferenceDepth ref(c, r);
    for (double x = 0.0; x <= 3.0; x += 0.5)
      for (double y = 0.0; y <= 3.0; y += 0.5)
        for (double z = 0.0; z <= 3.0; z += 0.5) {
          const Vec3 p(x, y, z);
          if (!ref.inside(p)) continue;
          const double expected = ref.depth(p);
          EXPECT_NEAR(cloud.signedDistance(p), -expected, 1e-9 * std::max(1.0, expected))
              << "r = " << r << ", p = " << p.transpose();
        }
  }
  // Two balls: the nearest boundary from the midpoint is the circle x = 0.
  const PointCloudObstacle two({Vec3(-0.5, 0, 0), Vec3(0.5, 0, 0)}, 1.0);
  EXPECT_NEAR(two.signedDistance(Vec3::Zero()), -std::sqrt(0.75), 1e-15);
  EXPECT_DOUBLE_EQ(two.signedDistance(Vec3(2.5, 0, 0)), 1.0);
  EXPECT_DOUBLE_EQ(two.signedDistance(Vec3(1.5, 0, 0)), 0.0);
  // A single ball: r - |p - c|, also at its centre.
  const PointCloudObstacle one({Vec3(1, 2, 3)}, 2.0);
  EXPECT_DOUBLE_EQ(one.signedDistance(Vec3(1, 2, 3)), -2.0);
  EXPECT_DOUBLE_EQ(one.signedDistance(Vec3(1.5, 2, 3)), -1.5);
}

// Fibonacci points on every sphere, kept when no other ball holds them:
// points of the boundary, so none is nearer p than the depth, and with fine
// sampling the nearest is close to it.
TEST(PointCloudDepth, NoSampledBoundaryPointIsNearerThanTheDepth) {
  const double r = 1.0;
  const std::size_t kSamples = 4000;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  std::size_t probes = 0, close = 0;
  unsigned seed = 400;
  for (const std::vector<Vec3>& c : testClouds(r)) {
    const PointCloudObstacle cloud(c, r);
    std::vector<Vec3> boundary;
    for (std::size_t i = 0; i < c.size(); ++i)
      for (std::size_t k = 0; k < kSamples; ++k) {
        const double z = 1.0 - 2.0 * (static_cast<double>(k) + 0.5) / kSamples;
        const double rho = std::sqrt(1.0 - z * z);
        const double phi = golden * static_cast<double>(k);
        const Vec3 x = c[i] + r * Vec3(rho * std::cos(phi), rho * std::sin(phi), z);
        bool in_other = false;
        for (std::size_t j = 0; j < c.size() && !in_other; ++j)
          in_other = j != i && (x - c[j]).norm() < r;
        if (!in_other) boundary.push_back(x);
      }
    const ReferenceDepth ref(c, r);
    for (const Vec3& p : insideProbes(c, r, ref, seed++, 40)) {
      const double depth = -cloud.signedDistance(p);
      double sampled = std::numeric_limits<double>::infinity();
      for (const Vec3& x : boundary) sampled = std::min(sampled, (x - p).norm());
      EXPECT_GE(sampled, depth - 1e-9) << "p = " << p.transpose();
      ++probes;
      close += sampled < depth + 0.1 * r;
    }
  }
  // Some exposed patches are smaller than the samples' spacing (about
  // 0.06 r): nearly always close all the same.
  EXPECT_GT(static_cast<double>(close), 0.95 * static_cast<double>(probes));
}

// Along the segment from p to its nearest boundary point q the signed
// distance is -|x - q| exactly, 0 at q; it is
// 1-Lipschitz across the boundary; the gradient points to increasing
// signed distance (a finite difference agrees).
// A solid block far denser than r (21^3 points 0.2 r apart): every inside
// query is past the budget (more than 4096 balls within 3 r), so the answer
// is a lower bound on the depth: at least the deepest single ball's depth
// and never more than the distance to a boundary point found here by hand
// (the radial point beyond a face's centre ball, checked against every
// ball). It comes back, and deep inside it is far below r - |p - c|'s r.
TEST(PointCloudDepth, PastTheBudgetALowerBoundBetweenKnownBounds) {
  const double r = 1.0, step = 0.2;
  std::vector<Vec3> c;
  for (int i = 0; i <= 20; ++i)
    for (int j = 0; j <= 20; ++j)
      for (int k = 0; k <= 20; ++k) c.emplace_back(i * step, j * step, k * step);
  const PointCloudObstacle cloud(c, r);
  const auto covered = [&](const Vec3& q) {
    for (const Vec3& ci : c)
      if ((q - ci).squaredNorm() < (1.0 - 1e-10) * r * r) return true;
    return false;
  };
  std::mt19937 rng(500);
  std::uniform_real_distribution<double> u(0.5, 3.5);
  for (int n = 0; n < 20; ++n) {
    const Vec3 p(u(rng), u(rng), u(rng));
    double nearest = 1e9;
    for (const Vec3& ci : c) nearest = std::min(nearest, (p - ci).norm());
    // A boundary point: beyond the face x = 0 from p's projection onto it.
    const Vec3 face(-r, std::round(p.y() / step) * step, std::round(p.z() / step) * step);
    ASSERT_FALSE(covered(face));
    const double d = -cloud.signedDistance(p);
    EXPECT_GE(d, r - nearest - 1e-12) << p.transpose();
    EXPECT_LE(d, (face - p).norm() + 1e-12) << p.transpose();
    const geometry::DistanceResult full = cloud.distance(p);
    EXPECT_DOUBLE_EQ(full.distance, -d);
    EXPECT_NEAR(full.gradient_W.norm(), 1.0, 1e-12);
  }
}

TEST(PointCloudDepth, ContinuousAndLipschitzAcrossTheBoundary) {
  const double r = 1.0;
  std::mt19937 rng(500);
  std::normal_distribution<double> g(0.0, 1.0);
  for (const std::vector<Vec3>& c : testClouds(r)) {
    const PointCloudObstacle cloud(c, r);
    const ReferenceDepth ref(c, r);
    for (const Vec3& p : insideProbes(c, r, ref, 501, 30)) {
      const DistanceResult full = cloud.distance(p);
      const Vec3 q = full.nearest_W;
      const double D = -full.distance;
      for (double t : {0.0, 0.25, 0.5, 0.9, 0.999, 1.0}) {
        const Vec3 x = p + t * (q - p);
        EXPECT_NEAR(cloud.signedDistance(x), -(1.0 - t) * D, 1e-9) << t;
      }
      EXPECT_NEAR(cloud.signedDistance(q), 0.0, 1e-9);
      // A finite difference along the gradient: slope 1 (towards q it is
      // exact, even where the nearest point is not unique).
      const double h = 1e-4 * D;
      EXPECT_NEAR((cloud.signedDistance(p + h * full.gradient_W) - full.distance) / h, 1.0, 1e-6);
      // Lipschitz between p and random points around it, in and out.
      for (int k = 0; k < 10; ++k) {
        const Vec3 x = p + (0.1 + 0.5 * k) * r * Vec3(g(rng), g(rng), g(rng)).normalized();
        EXPECT_LE(std::abs(cloud.signedDistance(x) - full.distance), (x - p).norm() + 1e-12);
      }
    }
  }
}

// free_inside: the complement's signed distance is the depth, positive.
TEST(PointCloudDepth, FreeInsideGivesTheExactClearance) {
  auto cloud = std::make_shared<PointCloudObstacle>(
      std::vector<Vec3>{Vec3(-0.5, 0, 0), Vec3(0.5, 0, 0)}, 1.0);
  const ComplementObstacle lumen(cloud);
  EXPECT_NEAR(lumen.signedDistance(Vec3::Zero()), std::sqrt(0.75), 1e-15);
  EXPECT_NEAR(lumen.distance(Vec3::Zero()).distance, std::sqrt(0.75), 1e-15);
  EXPECT_DOUBLE_EQ(lumen.signedDistance(Vec3(2.5, 0, 0)), -1.0);
}

TEST(PointCloud, RefusesBadConstruction) {
  EXPECT_THROW(PointCloudObstacle({}, 1.0), std::invalid_argument);
  EXPECT_THROW(PointCloudObstacle({Vec3::Zero()}, 0.0), std::invalid_argument);
  EXPECT_THROW(PointCloudObstacle({Vec3::Zero()}, std::nan("")), std::invalid_argument);
  EXPECT_THROW(PointCloudObstacle({Vec3(0, std::nan(""), 0)}, 1.0), std::invalid_argument);
}

// ---- files -----------------------------------------------------------------

const std::vector<Vec3> kPoints = {{1.5, -2.25, 3.0}, {0.0, 0.0, 0.0}, {-7.125, 8.5, 1e-3}};

template <class T>
void put(std::string& out, T v, bool big) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big) std::reverse(b, b + sizeof(T));
  out.append(reinterpret_cast<const char*>(b), sizeof(T));
}

// A PLY with a `face` element before the vertices (so a reader must read
// past lists), doubles for x, y, z among other properties, and a trailing
// element after them.
std::string plyFile(const std::string& format) {
  std::string header = "ply\nformat " + format +
                       " 1.0\ncomment written by the test\nelement face 2\n"
                       "property list uchar int vertex_indices\nelement vertex 3\n"
                       "property float nx\nproperty double x\nproperty double y\n"
                       "property uchar red\nproperty double z\nelement edge 1\n"
                       "property int vertex1\nproperty int vertex2\nend_header\n";
  if (format == "ascii") {
    std::string body = "3 0 1 2\n4 0 1 2 1\n";
    for (const Vec3& p : kPoints)
      body += "0.5 " + std::to_string(p.x()) + " " + std::to_string(p.y()) + " 200 " +
              std::to_string(p.z()) + "\n";
    return header + body + "0 1\n";
  }
  const bool big = format == "binary_big_endian";
  std::string body;
  put<unsigned char>(body, 3, big);
  for (int i : {0, 1, 2}) put<std::int32_t>(body, i, big);
  put<unsigned char>(body, 4, big);
  for (int i : {0, 1, 2, 1}) put<std::int32_t>(body, i, big);
  for (const Vec3& p : kPoints) {
    put<float>(body, 0.5f, big);
    put<double>(body, p.x(), big);
    put<double>(body, p.y(), big);
    put<unsigned char>(body, 200, big);
    put<double>(body, p.z(), big);
  }
  put<std::int32_t>(body, 0, big);
  put<std::int32_t>(body, 1, big);
  return header + body;
}

TEST(PointCloudFile, ReadsEveryPlyEncoding) {
  test::TempDir dir;
  for (const std::string format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    const std::string path = dir.write("cloud-" + format + ".ply", plyFile(format));
    const std::vector<Vec3> points = readPointCloudFile(path);
    ASSERT_EQ(points.size(), kPoints.size()) << format;
    for (std::size_t i = 0; i < points.size(); ++i)
      EXPECT_LE((points[i] - kPoints[i]).norm(), format == "ascii" ? 1e-6 : 0.0) << format;
  }
}

// PLY files written by a real library: assimp's exporter ("ply" is ASCII,
// "plyb" binary little endian, with normals and faces after the
// vertices), from an icosphere imported from STL.
TEST(PointCloudFile, ReadsThePlyFilesAssimpWrites) {
  test::TempDir dir;
  const TriangleMesh sphere = test::icosphere(2, 7.5, Vec3(1, -2, 3));
  test::writeStl(dir.file("sphere.stl"), sphere, true);
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(dir.file("sphere.stl"),
                                           aiProcess_JoinIdenticalVertices);  // as a user would
  ASSERT_NE(scene, nullptr) << importer.GetErrorString();
  for (const char* format : {"ply", "plyb"}) {
    const std::string path = dir.file(std::string("sphere-") + format + ".ply");
    Assimp::Exporter exporter;
    ASSERT_EQ(exporter.Export(scene, format, path), aiReturn_SUCCESS) << exporter.GetErrorString();
    const std::vector<Vec3> points = readPointCloudFile(path);
    // The STL's three corners a triangle (assimp keeps them apart: their
    // facet normals differ), so the same vertex set, each thrice or more
    // (STL rounds to float): each point is a vertex and each vertex a point.
    EXPECT_EQ(points.size(), 3 * sphere.triangles.size()) << format;
    const PointCloudObstacle cloud(points, 1.0);
    for (const Vec3& v : sphere.vertices) EXPECT_NEAR(cloud.signedDistance(v), -1.0, 1e-5);
    const PointCloudObstacle vertices(sphere.vertices, 1.0);
    for (const Vec3& p : points) EXPECT_NEAR(vertices.signedDistance(p), -1.0, 1e-5);
  }
}

TEST(PointCloudFile, ReadsXyzTextWithCommentsSeparatorsAndExtraColumns) {
  test::TempDir dir;
  const std::string path = dir.write("cloud.xyz",
                                     "# x y z nx ny nz\n"
                                     "1.5 -2.25 3 0 0 1\n"
                                     "\n"
                                     "0,0,0   # the origin\n"
                                     "-7.125;8.5;+1e-3\r\n");
  const std::vector<Vec3> points = readPointCloudFile(path);
  ASSERT_EQ(points.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(points[i], kPoints[i]);
  // .txt and .csv are read the same way.
  EXPECT_EQ(readPointCloudFile(dir.write("c.csv", "1,2,3\n")).size(), 1u);
  EXPECT_EQ(readPointCloudFile(dir.write("c.TXT", "1 2 3\n4 5 6")).size(), 2u);
}

// Every refusal names the file; none crashes or allocates what the file
// cannot hold.
TEST(PointCloudFile, RefusesMalformedFilesNamingThem) {
  test::TempDir dir;
  const std::string good = plyFile("binary_little_endian");
  struct Bad {
    std::string name, content, expect;
  };
  std::string huge = good;
  huge.replace(huge.find("element vertex 3"), 16, "element vertex 99999999999");
  std::string no_z = plyFile("ascii");
  no_z.replace(no_z.find("property double z"), 17, "property double w");
  const std::vector<Bad> bad = {
      {"truncated.ply", good.substr(0, good.size() - 20), "ends inside"},
      {"huge.ply", huge, "99999999999"},
      {"noz.ply", no_z, "x, y and z"},
      {"novertex.ply", "ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no vertex element"},
      {"noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "end_header"},
      {"format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n", "unknown PLY format"},
      {"type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
       "property"},
      {"word.ply",
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n1 2 three\n",
       "expected a number"},
      {"short.ply",
       "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n1 2 3\n",
       "the header says 2 vertices"},
      {"list.ply",
       std::string("ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list uint int "
                   "i\nelement vertex 1\nproperty float x\nproperty float y\nproperty float "
                   "z\nend_header\n\xff\xff\xff\x7f") +
           std::string(12, '\0'),
       "list longer"},
      {"nan.xyz", "1 2 3\nnan 0 0\n", "line 2: coordinate is not a finite number"},
      {"two.xyz", "1 2 3\n4 5\n", "line 2: expected three coordinates"},
      {"word.xyz", "1 2 x3\n", "line 1: expected a number"},
      {"empty.xyz", "# nothing\n\n", "no points"},
      {"cloud.las", "LASF", "unknown point cloud format \".las\""},
  };
  for (const Bad& b : bad) {
    const std::string path = dir.write(b.name, b.content);
    try {
      readPointCloudFile(path);
      ADD_FAILURE() << b.name << " was read";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path), std::string::npos) << what;
      EXPECT_NE(what.find(b.expect), std::string::npos) << b.name << ": " << what;
    }
  }
  EXPECT_THROW(readPointCloudFile(dir.file("missing.ply")), InputError);
}

// Through the loader: scale (file units) and transform apply to the points,
// the radius stays in scene units.
TEST(PointCloudFile, LoaderPlacesPointsAndKeepsTheRadiusInSceneUnits) {
  test::TempDir dir;
  ObstacleSpec spec =
      ObstacleSpec::fromFile(ObstacleKind::kPoints, dir.write("c.xyz", "1 0 0\n0 2 0\n"));
  FileSource& file = *spec.file();
  file.scale = 10.0;  // cm file, mm scene
  file.transform(0, 3) = 5.0;
  file.radius = 1.5;
  const auto obstacle = loadObstacle(spec);
  EXPECT_EQ(obstacle->type(), "points");
  EXPECT_NEAR(obstacle->signedDistance(Vec3(15, 0, 0)), -1.5, 1e-12);
  EXPECT_NEAR(obstacle->signedDistance(Vec3(5, 20, 4)), 2.5, 1e-12);
}

// The field cache tells clouds of one file with other radii apart (a field
// of 1 mm balls served for 2 mm ones would be wrong everywhere).
TEST(PointCloudFile, FieldCacheKeyHoldsTheRadius) {
  test::TempDir dir;
  ObstacleSpec spec =
      ObstacleSpec::fromFile(ObstacleKind::kPoints, dir.write("c.xyz", "1 0 0\n0 2 0\n"));
  spec.file()->radius = 1.0;
  const auto one = loadObstacle(spec);
  const std::uint64_t key_one = distanceFieldKey(*one, spec, DistanceFieldOptions{});
  EXPECT_EQ(key_one, distanceFieldKey(*one, spec, DistanceFieldOptions{}));
  spec.file()->radius = 2.0;
  const auto two = loadObstacle(spec);
  EXPECT_NE(key_one, distanceFieldKey(*two, spec, DistanceFieldOptions{}));
}

}  // namespace
}  // namespace cannula::geometry
