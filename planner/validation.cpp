#include "cannula/planner/validation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

namespace cannula::planner {

namespace {

struct ArcSearch {
  double min_clearance = std::numeric_limits<double>::infinity();
  bool certified = true;  // every piece's lower bound above zero
};

// Branch and bound over one arc against one obstacle; see validate()'s comment.
ArcSearch searchArc(const kinematics::Arc& arc, const geometry::Obstacle& obstacle,
                    double required, double spacing, double accuracy) {
  ArcSearch out;
  auto clearance_at = [&](double t) { return obstacle.signedDistance(arc.point(t)) - required; };
  // The ends are evaluated exactly; pieces are then judged by their midpoints.
  out.min_clearance = std::min(clearance_at(0.0), clearance_at(arc.length));
  struct Piece {
    double a, b;
  };
  std::vector<Piece> stack;
  const auto pieces = static_cast<std::size_t>(std::max(1.0, std::ceil(arc.length / spacing)));
  for (std::size_t j = 0; j < pieces; ++j)
    stack.push_back({arc.length * j / pieces, arc.length * (j + 1) / pieces});
  // Below this half-length a piece is not split further (floating point floor).
  const double floor_half = 1e-12 * std::max(1.0, arc.length);
  // Splitting only to sharpen the reported minimum stops after this many
  // evaluations (a flat stretch, such as an arc concentric with a sphere,
  // would otherwise need length / accuracy of them); certifying never stops.
  long budget = 200000;
  while (!stack.empty()) {
    const Piece piece = stack.back();
    stack.pop_back();
    const double half = 0.5 * (piece.b - piece.a);
    const double mid = piece.a + half;
    const double d = clearance_at(mid);
    --budget;
    out.min_clearance = std::min(out.min_clearance, d);
    const double lower = d - half;
    const bool undecided = lower <= 0.0 && d > 0.0 && out.min_clearance > 0.0;
    // The reported minimum is wanted to `accuracy`, or to 0.1 % of its size.
    const double wanted = std::max(accuracy, 1e-3 * std::abs(out.min_clearance));
    const bool may_hold_lower = budget > 0 && lower < out.min_clearance - wanted;
    if (!undecided && !may_hold_lower) continue;
    if (half <= floor_half) {
      if (undecided) out.certified = false;
      continue;
    }
    stack.push_back({piece.a, mid});
    stack.push_back({mid, piece.b});
  }
  if (out.min_clearance <= 0.0) out.certified = false;
  return out;
}

std::string format(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

}  // namespace

ValidationReport validate(const kinematics::KinematicModel& model,
                          const geometry::ObstacleSet& obstacles, const Eigen::VectorXd& q,
                          const Eigen::Vector3d& target, const ValidationOptions& options) {
  ValidationReport report;
  const kinematics::Backbone backbone = model.backbone(q);
  report.tip = backbone.tip();
  report.tip_error = (backbone.tip() - target).norm();
  report.tip_ok = report.tip_error <= options.tolerance;

  report.lengths_ok = true;
  std::size_t bad_tube = 0;
  for (std::size_t i = 0; i < model.tubeCount(); ++i) {
    const double l = kinematics::length(q, i);
    if (!(l >= model.tube(i).min_length && l <= model.tube(i).max_length)) {
      report.lengths_ok = false;
      bad_tube = i;
      break;
    }
  }

  report.min_clearance = std::numeric_limits<double>::infinity();
  report.clearance_ok = true;
  const auto& arcs = backbone.arcs();
  for (std::size_t i = 0; i < arcs.size(); ++i) {
    const double required = 0.5 * model.tube(i).outer_diameter + options.clearance;
    // A zero-length arc is its start point, already covered by the arc before
    // (or the base, checked here for the first arc).
    if (!(arcs[i].length > 0.0) && i > 0) continue;
    for (std::size_t j = 0; j < obstacles.size(); ++j) {
      const ArcSearch s = searchArc(arcs[i], obstacles[j], required, options.spacing, options.accuracy);
      if (!s.certified) report.clearance_ok = false;
      if (s.min_clearance < report.min_clearance) {
        report.min_clearance = s.min_clearance;
        report.closest_obstacle = obstacles[j].name();
      }
    }
  }

  report.valid = report.tip_ok && report.lengths_ok && report.clearance_ok;
  if (!report.tip_ok) {
    report.reason = "tip is " + format(report.tip_error) + " from the target (tolerance " +
                    format(options.tolerance) + ")";
  } else if (!report.lengths_ok) {
    report.reason = "tube " + std::to_string(bad_tube + 1) + " length outside its bounds";
  } else if (!report.clearance_ok) {
    report.reason = report.min_clearance <= 0.0
                        ? "backbone violates the required clearance of obstacle '" +
                              report.closest_obstacle + "' by " + format(-report.min_clearance)
                        : "clearance from obstacle '" + report.closest_obstacle +
                              "' could not be certified";
  }
  return report;
}

}  // namespace cannula::planner
