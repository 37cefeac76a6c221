#include "cannula/planner/validation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "cannula/core/math.h"

namespace cannula::planner {

namespace {

struct ArcSearch {
  double min_clearance = std::numeric_limits<double>::infinity();
  bool certified = true;  // every piece's lower bound above zero
  bool finite = true;     // every distance the obstacle answered was a finite number
};

// Distance from p to the box (0 inside): a lower bound on the distance to
// anything the box contains.
double boxDistance(const geometry::Aabb& box, const Eigen::Vector3d& p) {
  // (cwiseMax of a NaN may give either operand, so a NaN box says so here.)
  if (box.min.hasNaN() || box.max.hasNaN() || p.hasNaN())
    return std::numeric_limits<double>::quiet_NaN();
  return (box.min - p).cwiseMax(p - box.max).cwiseMax(Eigen::Vector3d::Zero()).norm();
}

// A lower bound on the distance to the obstacle over the chord from a to b
// (length `chord`) given the exact distances da, db >= 0 of its ends. The
// obstacle misses the open balls B(a, da) and B(b, db), so a point of the
// chord is at least as far from it as from the boundary of their union. When
// the balls overlap (|da - db| <= chord < da + db, the first by the
// Lipschitz property) that boundary's nearest points to the chord lie on the
// circle where the spheres meet: the circle's plane cuts the chord at h from
// a, its radius is rho, and the chord's points are sqrt((t - h)^2 + rho^2)
// from it. Else the Lipschitz bound (da + db - chord) / 2.
double chordLowerBound(double da, double db, double chord) {
  const double lipschitz = 0.5 * (da + db - chord);
  if (!(da > 0.0 && db > 0.0) || da + db <= chord) return lipschitz;
  if (chord <= 0.0) return std::min(da, db);
  const double h = (chord * chord + da * da - db * db) / (2.0 * chord);
  double bound;
  if (h <= 0.0) {
    bound = da;
  } else if (h >= chord) {
    bound = db;
  } else {
    bound = std::sqrt(std::max(0.0, da * da - h * h));
  }
  // Rounding: never claim more than the ends themselves, nor less than Lipschitz.
  return std::max(lipschitz, std::min(bound, std::min(da, db)));
}

// How far a circular arc piece of length `length` and curvature k (length * k
// <= 1 here) strays from its chord: the sagitta (1 - cos(length k / 2)) / k.
double sagitta(double length, double k) {
  if (!(k > 0.0)) return 0.0;
  return (1.0 - std::cos(0.5 * length * k)) / k;
}

// certify_only's upper bound for a distance query at a sample that will be
// an end of pieces of at most `piece_length` (of at most one radian): at or
// beyond it the exact value cannot change any decision of searchArc, so an
// obstacle may stop early there (DistanceRequest::upper_bound). Why: with c
// and s a bound on such a piece's chord and sagitta, let a sample answer
// d' >= B = required + (c + s) + margin, with true distance d >= d'. The
// other end's true distance is >= d - c (the distance is 1-Lipschitz) and
// its answer, exact or itself cut at a bound >= B, is >= B - c too; so, by
// true values and by the answers alike, the piece's lower bound, at least
// (da + db - c) / 2 - s - required, is >= margin > 0: certified. Child
// pieces are shorter, so that holds for every piece the sample ends; and
// such a sample is no violation either way (searchArc does not count it in
// the minimum, whose exact value could be larger). The margin covers the
// rounding of the distances (relative 1e-16 of the coordinates' size
// `scale`) and of the chord: the verdict and the samples taken stay those
// of exact queries.
//
// (When the minimum is wanted, B = required + (c + s) + max(minimum, 0)
// would do the same for the midpoints, but the samples it cuts lie close to
// the obstacle, where deciding their sign without the nearest triangle (a
// mesh's winding number) costs more than the exact query: measured slower
// in bench_planner's BM_ValidateNearMesh, so full validation asks exactly.)
double certifyBound(const kinematics::Arc& arc, double piece_length, double required,
                    double scale) {
  const double k = std::max(arc.curvature, 0.0);
  // Chord and sagitta of a piece of a circle (a line for k = 0), both
  // increasing with the piece's length up to half a turn.
  const double chord = k > 0.0 ? 2.0 * std::sin(0.5 * piece_length * k) / k : piece_length;
  const double cs = chord + sagitta(piece_length, k);
  const double margin = 1e-9 * (std::abs(required) + cs + scale);
  const double bound = required + cs + margin;
  return std::isnan(bound) ? std::numeric_limits<double>::infinity() : bound;
}

// The part of an arc whose points are all of its points: an arc bent through
// more than a full turn retraces its circle, so one turn is searched (a tube
// of tiny radius of curvature cannot make the search take millions of pieces).
double searchedLength(const kinematics::Arc& arc) {
  if (!(arc.curvature > 0.0)) return arc.length;
  return std::min(arc.length, kTwoPi / arc.curvature);
}

// Branch and bound over one arc against one obstacle; see validate()'s comment.
ArcSearch searchArc(const kinematics::Arc& arc, const geometry::Obstacle& obstacle, double required,
                    double spacing, double accuracy, bool certify_only) {
  ArcSearch out;
  struct Piece {
    double a, b;    // arc length interval
    double da, db;  // signed distances of its ends
  };
  // A NaN or infinite distance certifies nothing: std::min would keep the
  // other operand and every comparison with NaN is false, so it would pass
  // as clear. It fails the arc (and an infinite one too: a real obstacle is
  // at a finite distance from every finite point).
  // Each query carries the upper bound beyond which its exact value cannot
  // change the search (see certifyBound); a value at or above it is not
  // counted in the minimum.
  auto distance_at = [&](double t, double bound) {
    const double d =
        obstacle.distance(arc.point(t), geometry::DistanceRequest::bounded(bound)).distance;
    if (!std::isfinite(d)) out.finite = false;
    return d;
  };
  auto count = [&](double d, double bound) {
    if (!(d >= bound)) out.min_clearance = std::min(out.min_clearance, d - required);
  };
  const double scale = arc.p_WS.norm() + arc.length;
  auto nonFinite = [&]() {
    out.finite = false;
    out.certified = false;
    out.min_clearance = -std::numeric_limits<double>::infinity();
    return out;
  };
  std::vector<Piece> stack;
  // Pieces of at most one radian, so each is a minor arc within its sagitta
  // of its chord, and at most `spacing` long (the first alone matters for the
  // verdict, so the second is capped: a tiny spacing costs no more than that).
  constexpr double kMostPieces = 1e6;
  const double length = searchedLength(arc);
  double count_pieces = std::ceil(length * std::max(arc.curvature, 0.0));
  if (spacing > 0.0 && std::isfinite(spacing))
    count_pieces = std::max(count_pieces, std::min(std::ceil(length / spacing), kMostPieces));
  const auto pieces = static_cast<std::size_t>(std::max(1.0, count_pieces));
  std::vector<double> ends(pieces + 1);
  constexpr double kExact = std::numeric_limits<double>::infinity();
  const double end_bound =
      certify_only ? certifyBound(arc, length / static_cast<double>(pieces), required, scale)
                   : kExact;
  for (std::size_t j = 0; j <= pieces; ++j) {
    ends[j] = distance_at(length * j / pieces, end_bound);
    if (!out.finite) return nonFinite();
    count(ends[j], end_bound);
  }
  for (std::size_t j = pieces; j-- > 0;)
    stack.push_back({length * j / pieces, length * (j + 1) / pieces, ends[j], ends[j + 1]});
  // Below this length a piece is not split further (floating point floor).
  const double floor_length = 2e-12 * std::max(1.0, length);
  // Splitting only to sharpen the reported minimum stops after this many
  // evaluations (a flat stretch, such as an arc concentric with a sphere,
  // needs many of them); certifying never stops.
  long budget = 200000;
  while (!stack.empty()) {
    if (certify_only && out.min_clearance <= 0.0) break;  // decided: a violation
    const Piece piece = stack.back();
    stack.pop_back();
    const double piece_length = piece.b - piece.a;
    const double chord = (arc.point(piece.b) - arc.point(piece.a)).norm();
    const double lower = chordLowerBound(piece.da, piece.db, chord) -
                         sagitta(piece_length, arc.curvature) - required;
    const bool undecided = lower <= 0.0 && out.min_clearance > 0.0;
    // The reported minimum is wanted to `accuracy`, or to 0.1 % of its size.
    const double wanted = std::max(accuracy, 1e-3 * std::abs(out.min_clearance));
    const bool may_hold_lower = !certify_only && budget > 0 && lower < out.min_clearance - wanted;
    if (!undecided && !may_hold_lower) continue;
    if (piece_length <= floor_length) {
      if (undecided) out.certified = false;
      continue;
    }
    const double mid = piece.a + 0.5 * piece_length;
    const double mid_bound =
        certify_only ? certifyBound(arc, 0.5 * piece_length, required, scale) : kExact;
    const double dm = distance_at(mid, mid_bound);
    if (!out.finite) return nonFinite();
    --budget;
    count(dm, mid_bound);
    stack.push_back({mid, piece.b, dm, piece.db});
    stack.push_back({piece.a, mid, piece.da, dm});
  }
  if (out.min_clearance <= 0.0) out.certified = false;
  return out;
}

// A lower bound on the distance from the arc to anything inside `box`: each
// piece of at most one radian lies in the ball about its chord's midpoint of
// radius half the chord plus the sagitta. -inf when the box has NaN bounds.
double arcBoxLowerBound(const kinematics::Arc& arc, const geometry::Aabb& box) {
  const double length = searchedLength(arc);
  const auto pieces =
      static_cast<std::size_t>(std::max(1.0, std::ceil(length * std::max(arc.curvature, 0.0))));
  double lower = std::numeric_limits<double>::infinity();
  Eigen::Vector3d a = arc.point(0.0);
  for (std::size_t j = 1; j <= pieces; ++j) {
    const Eigen::Vector3d b = arc.point(length * j / pieces);
    const Eigen::Vector3d m = 0.5 * (a + b);
    const double radius = 0.5 * (b - a).norm() + sagitta(length / pieces, arc.curvature);
    const double d = boxDistance(box, m) - radius;
    // A box with NaN bounds clears nothing (std::min would drop the NaN).
    if (std::isnan(d)) return -std::numeric_limits<double>::infinity();
    lower = std::min(lower, d);
    a = b;
  }
  return lower;
}

bool finiteCurve(const kinematics::Backbone& backbone) {
  if (!backbone.tip().allFinite() || !std::isfinite(backbone.totalLength()) ||
      !std::isfinite(backbone.uncertainty()))
    return false;
  for (const kinematics::Arc& arc : backbone.arcs())
    if (!arc.p_WS.allFinite() || !arc.R_WS.allFinite() || !std::isfinite(arc.length) ||
        !std::isfinite(arc.curvature))
      return false;
  return true;
}

// An invalid report for a number that is NaN or infinite (see validate()).
ValidationReport nonFiniteReport(ValidationReport report, const std::string& why) {
  report.valid = report.tip_ok = report.lengths_ok = report.clearance_ok = false;
  report.min_clearance = -std::numeric_limits<double>::infinity();
  if (!std::isfinite(report.tip_error)) report.tip_error = std::numeric_limits<double>::infinity();
  report.reason = why;
  return report;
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
  kinematics::checkConfigurationSize(q, model.tubeCount(), "validate");
  ValidationReport report;
  // A NaN or infinite number anywhere (the configuration, the curve it
  // gives, the target, the requirements) decides nothing but failure: no
  // comparison below may see one, as every comparison with NaN is false.
  if (!q.allFinite()) return nonFiniteReport(report, "the configuration is not a finite number");
  const kinematics::Backbone backbone = model.backbone(q);
  report.tip = backbone.tip();
  if (!finiteCurve(backbone)) return nonFiniteReport(report, "the backbone is not a finite curve");
  if (!target.allFinite()) return nonFiniteReport(report, "the target is not a finite point");
  report.tip_error = (backbone.tip() - target).norm();
  if (!std::isfinite(report.tip_error))
    return nonFiniteReport(report, "the tip's distance to the target is not a finite number");
  // (An infinite tolerance is a choice: any tip will do.)
  if (!std::isfinite(options.clearance) || std::isnan(options.tolerance))
    return nonFiniteReport(report, "the tolerance or clearance is not a finite number");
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
  // A model's linear constraints (physical models: translation bounds).
  Eigen::Index bad_constraint = -1;
  if (report.lengths_ok) {
    bad_constraint = model.violatedConstraint(q);
    report.lengths_ok = bad_constraint < 0;
  }

  report.stable = backbone.stable();
  const bool stable_ok = !report.stable || *report.stable || !options.require_stable;

  report.min_clearance = std::numeric_limits<double>::infinity();
  report.clearance_ok = true;
  bool finite = true;  // every distance asked was a finite number
  const auto& arcs = backbone.arcs();
  for (std::size_t i = 0; i < arcs.size() && finite; ++i) {
    const std::size_t tube = arcs[i].tube;
    // The model's own uncertainty about where its curve is (0 for arcs).
    const double required =
        0.5 * model.tube(tube).outer_diameter + options.clearance + backbone.uncertainty();
    if (!std::isfinite(required)) {
      return nonFiniteReport(report, "the clearance required of tube " + std::to_string(tube + 1) +
                                         " is not a finite number");
    }
    // A zero-length arc is its start point, already covered by the arc before
    // (or the base, checked here for the first arc).
    if (!(arcs[i].length > 0.0) && i > 0) continue;
    for (std::size_t j = 0; j < obstacles.size(); ++j) {
      // An obstacle whose box is too far from the whole arc to violate the
      // requirement, or (reporting the minimum) to come closer than the
      // minimum found so far, needs no distance query at all.
      // (A lumen fills everything outside its box: no bound from the box.)
      const double box_lower = obstacles[j].boundedByBox()
                                   ? arcBoxLowerBound(arcs[i], obstacles[j].bounds()) - required
                                   : -std::numeric_limits<double>::infinity();
      if (box_lower > 0.0 && (options.certify_only || box_lower >= report.min_clearance)) continue;
      const ArcSearch s = searchArc(arcs[i], obstacles[j], required, options.spacing,
                                    options.accuracy, options.certify_only);
      if (!s.finite) {
        report.clearance_ok = false;
        report.min_clearance = s.min_clearance;  // -inf: the worst of failures
        report.closest_obstacle = obstacles[j].name();
        finite = false;
        break;  // decided, and no later number could mean anything more
      }
      if (!s.certified) report.clearance_ok = false;
      if (s.min_clearance < report.min_clearance) {
        report.min_clearance = s.min_clearance;
        report.closest_obstacle = obstacles[j].name();
      }
      if (options.certify_only && !report.clearance_ok) break;  // decided
    }
    if (options.certify_only && !report.clearance_ok) break;
  }

  // A free entry (CONTRACT section 7): the base must lie in the region and
  // point within the cone, whatever else holds.
  std::string entry_why;
  const bool entry_ok =
      options.entry == nullptr ||
      options.entry->contains(EntryPose{model.base().p_WB, model.base().R_WB.col(2)}, &entry_why);

  report.valid =
      report.tip_ok && report.lengths_ok && report.clearance_ok && finite && stable_ok && entry_ok;
  if (!entry_ok) {
    report.reason = entry_why;
  } else if (!finite) {
    report.reason = "distance to obstacle '" + report.closest_obstacle + "' is not a finite number";
  } else if (!report.tip_ok) {
    report.reason = "tip is " + format(report.tip_error) + " from the target (tolerance " +
                    format(options.tolerance) + ")";
  } else if (!report.lengths_ok) {
    report.reason = bad_constraint >= 0
                        ? "the configuration violates constraint " +
                              std::to_string(bad_constraint + 1) +
                              " of the model (a tube's translation bounds)"
                        : "tube " + std::to_string(bad_tube + 1) + " length outside its bounds";
  } else if (!stable_ok) {
    report.reason =
        "the configuration is elastically unstable: the tubes can snap (planner.allow_unstable "
        "permits it)";
  } else if (!report.clearance_ok) {
    report.reason =
        report.min_clearance <= 0.0
            ? "backbone violates the required clearance of obstacle '" + report.closest_obstacle +
                  "' by " + format(-report.min_clearance)
            : "clearance from obstacle '" + report.closest_obstacle + "' could not be certified";
  }
  return report;
}

}  // namespace cannula::planner
