#include "cannula/planner/entry_space.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>

#include "cannula/core/math.h"
#include "cannula/planner/plan_result.h"

namespace cannula::planner {

namespace {

// Closest point of triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5).
Eigen::Vector3d closestOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                  const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + d1 / (d1 - d3) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0)
    return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Radical inverse of i in `base` (the Halton sequence's coordinate).
double radicalInverse(std::uint64_t i, std::uint64_t base) {
  double f = 1.0, r = 0.0;
  while (i > 0) {
    f /= static_cast<double>(base);
    r += f * static_cast<double>(i % base);
    i /= base;
  }
  return r;
}

double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// The seed's stream for entries (apart from initialConfiguration's streams).
std::mt19937_64 streamOf(std::uint64_t seed, int restart) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed & 0xffffffffu),
                    static_cast<std::uint32_t>(seed >> 32), static_cast<std::uint32_t>(restart),
                    0x656e7472u /* "entr" */};
  return std::mt19937_64(seq);
}

// Unit vectors completing z to a right-handed frame.
void completeFrame(const Eigen::Vector3d& z, Eigen::Vector3d& x, Eigen::Vector3d& y) {
  const Eigen::Vector3d a =
      std::abs(z.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  x = (a - a.dot(z) * z).normalized();
  y = z.cross(x);
}

// Centres of the candidates that farthest-point order runs over.
std::vector<Eigen::Vector3d> sites(const EntryRegion& region) {
  if (region.kind == EntryRegion::Kind::kPoints) return region.points;
  std::vector<Eigen::Vector3d> c;
  c.reserve(region.triangles.size());
  for (const auto& t : region.triangles)
    c.push_back((region.points[static_cast<std::size_t>(t[0])] +
                 region.points[static_cast<std::size_t>(t[1])] +
                 region.points[static_cast<std::size_t>(t[2])]) /
                3.0);
  return c;
}

// Farthest-point order of `s`, from the site nearest `from` (ties: lowest index).
std::vector<std::size_t> farthestPointOrder(const std::vector<Eigen::Vector3d>& s,
                                            const Eigen::Vector3d& from) {
  std::vector<std::size_t> order;
  if (s.empty()) return order;
  std::vector<double> d(s.size());
  std::size_t first = 0;
  for (std::size_t i = 0; i < s.size(); ++i)
    if ((s[i] - from).squaredNorm() < (s[first] - from).squaredNorm()) first = i;
  for (std::size_t i = 0; i < s.size(); ++i) d[i] = (s[i] - s[first]).squaredNorm();
  order.push_back(first);
  // The first 256 in farthest-point order (more than restarts ever run); the
  // tail stays in index order, so a large patch costs 256 passes over it.
  const std::size_t n = std::min<std::size_t>(s.size(), 256);
  std::vector<bool> taken(s.size(), false);
  taken[first] = true;
  while (order.size() < n) {
    std::size_t best = s.size();
    for (std::size_t i = 0; i < s.size(); ++i)
      if (!taken[i] && (best == s.size() || d[i] > d[best])) best = i;
    order.push_back(best);
    taken[best] = true;
    for (std::size_t i = 0; i < s.size(); ++i)
      d[i] = std::min(d[i], (s[i] - s[best]).squaredNorm());
  }
  for (std::size_t i = 0; i < s.size(); ++i)
    if (!taken[i]) order.push_back(i);
  return order;
}

}  // namespace

double EntryRegion::distance(const Eigen::Vector3d& p) const {
  switch (kind) {
    case Kind::kSphere:
      return std::max(0.0, (p - center).norm() - radius);
    case Kind::kDisc: {
      const Eigen::Vector3d v = p - center;
      const double h = v.dot(normal);
      const double rho = (v - h * normal).norm();
      const double out = std::max(0.0, rho - radius);
      return std::hypot(h, out);
    }
    case Kind::kPoints: {
      double best = std::numeric_limits<double>::infinity();
      for (const Eigen::Vector3d& q : points) best = std::min(best, (p - q).norm());
      return best;
    }
    case Kind::kMesh: {
      double best = std::numeric_limits<double>::infinity();
      for (const auto& t : triangles)
        best = std::min(best, (p - closestOnTriangle(p, points[static_cast<std::size_t>(t[0])],
                                                     points[static_cast<std::size_t>(t[1])],
                                                     points[static_cast<std::size_t>(t[2])]))
                                  .norm());
      return best;
    }
  }
  return std::numeric_limits<double>::infinity();
}

EntrySpace::EntrySpace(const EntryPose& nominal, std::optional<Eigen::Vector3d> reference,
                       std::optional<EntryRegion> region, double cone)
    : nominal_{nominal.position, nominal.direction.normalized()},
      reference_(std::move(reference)),
      region_(std::move(region)),
      cone_(cone) {
  completeFrame(nominal_.direction, axis_x_, axis_y_);
  double extent = nominal_.position.cwiseAbs().maxCoeff();
  if (region_) {
    if (region_->kind == EntryRegion::Kind::kDisc) region_->normal.normalize();
    extent = std::max(extent, region_->center.cwiseAbs().maxCoeff() + region_->radius);
    for (const Eigen::Vector3d& p : region_->points)
      extent = std::max(extent, p.cwiseAbs().maxCoeff());
    if (region_->kind == EntryRegion::Kind::kPoints || region_->kind == EntryRegion::Kind::kMesh)
      order_ = farthestPointOrder(sites(*region_), nominal_.position);
    if (region_->kind == EntryRegion::Kind::kMesh && !region_->points.empty()) {
      Eigen::Vector3d lo = region_->points.front(), hi = lo;
      for (const Eigen::Vector3d& p : region_->points) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
      patch_size_ = 0.5 * (hi - lo).norm();
    }
  }
  position_tolerance_ = 1e-9 * (1.0 + extent);
}

EntryPose EntrySpace::pose(std::uint64_t seed, int restart) const {
  if (restart <= 0 || !free()) return nominal_;
  std::mt19937_64 rng = streamOf(seed, 0);
  // Cranley-Patterson rotation of the Halton sequence by the seed: stratified
  // over restarts, different per seed.
  double shift[5];
  for (double& s : shift) s = uniform01(rng);
  const std::uint64_t bases[5] = {2, 3, 5, 7, 11};
  double u[5];
  for (int k = 0; k < 5; ++k) {
    const double v = radicalInverse(static_cast<std::uint64_t>(restart), bases[k]) + shift[k];
    u[k] = v - std::floor(v);
  }
  EntryPose out = nominal_;
  if (region_) {
    const EntryRegion& g = *region_;
    switch (g.kind) {
      case EntryRegion::Kind::kSphere: {
        const double r = g.radius * std::cbrt(u[0]);
        const double z = 1.0 - 2.0 * u[1], phi = kTwoPi * u[2];
        const double s = std::sqrt(std::max(0.0, 1.0 - z * z));
        out.position = g.center + r * Eigen::Vector3d(s * std::cos(phi), s * std::sin(phi), z);
        break;
      }
      case EntryRegion::Kind::kDisc: {
        Eigen::Vector3d x, y;
        completeFrame(g.normal, x, y);
        const double r = g.radius * std::sqrt(u[0]), phi = kTwoPi * u[1];
        out.position = g.center + r * (std::cos(phi) * x + std::sin(phi) * y);
        break;
      }
      case EntryRegion::Kind::kPoints:
        out.position = g.points[order_[static_cast<std::size_t>(restart) % order_.size()]];
        break;
      case EntryRegion::Kind::kMesh: {
        const auto& t = g.triangles[order_[static_cast<std::size_t>(restart) % order_.size()]];
        std::mt19937_64 own = streamOf(seed, restart);
        double a = uniform01(own), b = uniform01(own);
        if (a + b > 1.0) {
          a = 1.0 - a;
          b = 1.0 - b;
        }
        const Eigen::Vector3d& p0 = g.points[static_cast<std::size_t>(t[0])];
        out.position = p0 + a * (g.points[static_cast<std::size_t>(t[1])] - p0) +
                       b * (g.points[static_cast<std::size_t>(t[2])] - p0);
        break;
      }
    }
  }
  if (cone_ > 0.0) {
    // Uniform in solid angle over the cap of half-angle cone_.
    const double c = 1.0 - u[3] * (1.0 - std::cos(cone_));
    const double s = std::sqrt(std::max(0.0, 1.0 - c * c)), phi = kTwoPi * u[4];
    out.direction =
        (c * nominal_.direction + s * (std::cos(phi) * axis_x_ + std::sin(phi) * axis_y_))
            .normalized();
  }
  return out;
}

int EntrySpace::moveCount() const {
  int n = 0;
  if (region_) {
    switch (region_->kind) {
      case EntryRegion::Kind::kSphere:
      case EntryRegion::Kind::kMesh:
        n = 3;
        break;
      case EntryRegion::Kind::kDisc:
        n = 2;
        break;
      case EntryRegion::Kind::kPoints:
        n = 0;
        break;
    }
  }
  return cone_ > 0.0 ? n + 2 : n;
}

double EntrySpace::initialStep(int k) const {
  const int positions = moveCount() - (cone_ > 0.0 ? 2 : 0);
  if (k >= positions) return 0.25 * cone_;
  return 0.25 * (region_->kind == EntryRegion::Kind::kMesh ? patch_size_ : region_->radius);
}

EntryPose EntrySpace::moved(const EntryPose& pose, int k, double step) const {
  EntryPose out = pose;
  const int positions = moveCount() - (cone_ > 0.0 ? 2 : 0);
  if (k < positions) {
    Eigen::Vector3d axis = Eigen::Vector3d::Unit(k);
    if (region_->kind == EntryRegion::Kind::kDisc) {
      Eigen::Vector3d x, y;
      completeFrame(region_->normal, x, y);
      axis = k == 0 ? x : y;
    }
    out.position += step * axis;
  } else {
    // A tilt about one of the axes completing start.direction to a frame.
    const Eigen::Vector3d& about = k == positions ? axis_x_ : axis_y_;
    out.direction = (Eigen::AngleAxisd(step, about) * pose.direction).normalized();
  }
  return project(out);
}

EntryPose EntrySpace::project(const EntryPose& pose) const {
  EntryPose out = pose;
  if (!region_) {
    out.position = nominal_.position;
  } else {
    const EntryRegion& g = *region_;
    switch (g.kind) {
      case EntryRegion::Kind::kSphere: {
        const Eigen::Vector3d v = pose.position - g.center;
        if (v.norm() > g.radius) out.position = g.center + v * (g.radius / v.norm());
        break;
      }
      case EntryRegion::Kind::kDisc: {
        Eigen::Vector3d v = pose.position - g.center;
        v -= v.dot(g.normal) * g.normal;
        if (v.norm() > g.radius) v *= g.radius / v.norm();
        out.position = g.center + v;
        break;
      }
      case EntryRegion::Kind::kPoints: {
        std::size_t best = 0;
        for (std::size_t i = 1; i < g.points.size(); ++i)
          if ((g.points[i] - pose.position).squaredNorm() <
              (g.points[best] - pose.position).squaredNorm())
            best = i;
        out.position = g.points[best];
        break;
      }
      case EntryRegion::Kind::kMesh: {
        double best = std::numeric_limits<double>::infinity();
        for (const auto& t : g.triangles) {
          const Eigen::Vector3d c = closestOnTriangle(
              pose.position, g.points[static_cast<std::size_t>(t[0])],
              g.points[static_cast<std::size_t>(t[1])], g.points[static_cast<std::size_t>(t[2])]);
          const double d = (c - pose.position).squaredNorm();
          if (d < best) {
            best = d;
            out.position = c;
          }
        }
        break;
      }
    }
  }
  const Eigen::Vector3d d = pose.direction.normalized();
  const double angle = std::atan2(d.cross(nominal_.direction).norm(), d.dot(nominal_.direction));
  if (angle > cone_) {
    // Along the great circle from start.direction through d, at the cone's rim.
    Eigen::Vector3d side = d - d.dot(nominal_.direction) * nominal_.direction;
    if (side.norm() > 0.0) {
      side.normalize();
      out.direction = std::cos(cone_) * nominal_.direction + std::sin(cone_) * side;
    } else {
      out.direction = nominal_.direction;
    }
  } else {
    out.direction = d;
  }
  return out;
}

kinematics::BasePose EntrySpace::base(const EntryPose& pose) const {
  if (reference_) {
    const Eigen::Vector3d z = pose.direction.normalized();
    // A reference parallel to the chosen direction has no component to keep:
    // the default axis rule then decides (the scene's reference is checked
    // against the nominal direction only).
    if ((*reference_ - reference_->dot(z) * z).norm() > 1e-9 * std::max(1.0, reference_->norm()))
      return kinematics::BasePose::fromDirection(pose.position, pose.direction, &*reference_);
  }
  return kinematics::BasePose::fromDirection(pose.position, pose.direction);
}

bool EntrySpace::contains(const EntryPose& pose, std::string* why) const {
  const double off =
      region_ ? region_->distance(pose.position) : (pose.position - nominal_.position).norm();
  if (!(off <= position_tolerance_)) {
    if (why) {
      std::ostringstream s;
      s << "the entry point lies " << off << " outside the start region";
      *why = s.str();
    }
    return false;
  }
  const double angle = std::atan2(pose.direction.normalized().cross(nominal_.direction).norm(),
                                  pose.direction.normalized().dot(nominal_.direction));
  if (!(angle <= cone_ + kAngleTolerance)) {
    if (why) {
      std::ostringstream s;
      s << "the insertion direction is " << angle * 180.0 / kPi
        << " degrees from start.direction, beyond the cone of " << cone_ * 180.0 / kPi;
      *why = s.str();
    }
    return false;
  }
  return true;
}

std::unique_ptr<kinematics::KinematicModel> modelAtPlanEntry(
    const kinematics::KinematicModel& model, const EntrySpace* entry, const PlanResult& plan) {
  if (entry == nullptr || !plan.start_position || !plan.start_direction) return nullptr;
  std::unique_ptr<kinematics::KinematicModel> moved =
      model.withBase(entry->base(EntryPose{*plan.start_position, *plan.start_direction}));
  if (moved == nullptr)
    throw std::invalid_argument(std::string("model '") + model.name() +
                                "' cannot move its base to the plan's entry");
  return moved;
}

}  // namespace cannula::planner
