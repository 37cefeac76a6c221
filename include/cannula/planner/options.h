/// @file
/// Planner options. In-class defaults are the paper's values in centimetres
/// (the method aside: the default is "sqp");
/// forUnits() converts them to a scene's units. Plain data (and an optional
/// clock), no dependencies.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

namespace cannula::planner {

class TipTable;
class EntrySpace;

/// The local method every restart runs (a scene's planner.method).
enum class Method {
  /// "sqp" (the default): the paper's problem by sequential quadratic
  /// programming with closed-form gradients and early-stopping restarts; fast.
  kSqp,
  /// "paper": the seed paper's penalty method exactly as published (numeric
  /// gradient, gradient descent, Armijo rule, mu schedule), the reference.
  kPaper,
};

/// The method's name in scene and plan files: "sqp" or "paper".
inline const char* methodName(Method method) { return method == Method::kPaper ? "paper" : "sqp"; }

/// The method named `name`, or nothing when no method has that name.
inline std::optional<Method> parseMethod(const std::string& name) {
  if (name == "sqp") return Method::kSqp;
  if (name == "paper") return Method::kPaper;
  return std::nullopt;
}

/// What an unknown method name is told: `unknown method "x" (expected "paper" or "sqp")`.
inline std::string unknownMethodMessage(const std::string& name) {
  return "unknown method \"" + name + "\" (expected \"paper\" or \"sqp\")";
}

/// parseMethod for library callers: throws std::invalid_argument with
/// unknownMethodMessage for an unknown name (the library never falls back to
/// a default).
inline Method methodFromName(const std::string& name) {
  if (const std::optional<Method> m = parseMethod(name)) return *m;
  throw std::invalid_argument(unknownMethodMessage(name));
}

/// Thrown by Planner::plan() when PlannerOptions::cancel asked it to stop
/// (a user's request, not bad input: no plan is returned).
class Cancelled : public std::runtime_error {
 public:
  Cancelled() : std::runtime_error("planning cancelled") {}
};

struct PlannerOptions {
  /// The local method (see Method); scene files name it "sqp" or "paper".
  Method method = Method::kSqp;

  // --- Problem (CONTRACT section 2) ---
  /// Tip-to-target distance a valid plan must reach (paper's delta, 0.3 cm).
  double tolerance = 0.3;
  /// Largest distance between cost sample points along the backbone (paper's a, 0.5 cm).
  double spacing = 0.5;

  /// Wall-clock limit for one target in seconds; 0 means none. When it runs
  /// out, restarts stop and the plan is judged on what was found so far (a
  /// valid plan found in time is still a success).
  /// Limits of kMaxTimeLimit (about 31 years) or more mean none.
  double time_limit = 0.0;
  static constexpr double kMaxTimeLimit = 1e9;
  /// The clock time_limit and PlanResult::time_s are measured on: seconds
  /// from any origin, never decreasing, safe to call from several threads.
  /// Empty (the default): std::chrono::steady_clock. A test or a simulation
  /// passes its own (one that advances a fixed step per reading, say) to
  /// make the time limit's effect deterministic.
  std::function<double()> clock;

  /// Asked before each restart starts (from the threads running restarts,
  /// possibly several at once: it must be thread safe); true stops the plan:
  /// plan() throws planner::Cancelled once the restarts under way end. The
  /// Python module's Ctrl-C hook. Empty (the default): never asked, so it
  /// cannot change a result.
  std::function<bool()> cancel;

  /// Told as each restart starts: its index (from 0) and how many restarts
  /// the plan runs as far as known then (the minimum `restarts`, more once
  /// they find no valid plan; the cap is max_restarts). Called from the
  /// threads running restarts, one call at a time under the planner's lock:
  /// it must be quick (the command line's status line). Empty (the default):
  /// never called, so it cannot change a result.
  std::function<void(int restart, int planned)> on_restart;

  // --- Restarts ---
  /// Restarts every target gets (the paper's 10): the minimum.
  int restarts = 10;
  /// When no valid plan exists after the global stage's starts and
  /// `restarts`, restarting goes on (random stream k >= restarts draws from
  /// its own seed, every other one from a wider length range, see
  /// initialConfiguration; with a global stage, in turn with its further
  /// candidates near the target) until a valid plan is found and `patience`
  /// further restarts did not improve it, the time limit runs out, or this
  /// many restarts have run in all (the stage's included; never fewer than
  /// global_starts + restarts). 0 (the default): 100 without a
  /// time limit (so an unreachable target costs at most ~10x a reachable
  /// one), 1'000'000 with one (the limit decides); for the "paper" method,
  /// the reference, `restarts` (it runs as published unless max_restarts is
  /// given). Set it to `restarts` for exactly `restarts` random restarts.
  int max_restarts = 0;
  std::uint64_t seed = 1;
  /// Initial length range of a straight tube without max_length (cm): the
  /// paper draws l_i in [0, r_i], which a straight tube does not have.
  double straight_initial_length = 10.0;

  // --- Penalty method ---
  /// Initial penalty weight. Units: cost per length, i.e. 1/length^3, so that
  /// a scene in mm poses the same problem as one in cm (1e4 /cm^3 = 10 /mm^3).
  double mu0 = 1e4;
  /// Growth of mu per penalty iteration, and the cap as a multiple of mu0.
  double beta = 10.0;
  double mu_max_factor = 1000.0;
  /// Penalty iterations (gradient descent solves) per restart; once mu reaches
  /// its cap the remaining iterations run at the cap.
  int max_penalty_iterations = 8;

  // --- Gradient descent with Armijo's rule ---
  /// Initial movement distance along the normalised steepest-descent
  /// direction, in q-space (the paper's epsilon = 1e-4).
  double initial_step = 1e-4;
  /// Sufficient-decrease constant of Armijo's rule.
  double armijo_sigma = 1e-4;
  /// Iterations per gradient descent solve.
  int max_iterations = 500;
  /// A solve stops when an iteration improves the objective by less than
  /// function_tolerance * (1 + |objective|).
  double function_tolerance = 1e-10;
  /// Central-difference steps of the numeric gradient: lengths (cm), rotations (rad).
  double gradient_step = 1e-6;
  double gradient_step_rotation = 1e-6;

  // --- "sqp" method (ours) ---
  /// Per restart: min c(q) subject to f(q) = target and the length bounds,
  /// by sequential quadratic programming (NLopt's SLSQP, BFGS Hessian) with
  /// closed-form gradients. The tip is held to tip_fraction * tolerance of
  /// the target (each coordinate to that over sqrt(3)), so the plan meets
  /// `tolerance` with a margin.
  double tip_fraction = 0.1;
  /// A restart ends when an iteration changes the cost by at most this
  /// fraction, or after sqp_evaluations cost evaluations.
  double cost_settle = 1e-4;
  int sqp_evaluations = 200;
  /// Restarts stop early once a valid plan exists and this many further
  /// restarts in a row did not lower the best valid cost by more than a
  /// relative 1e-6 ("sqp" only; the paper method always runs every
  /// restart). 0 (the default): never stop early, so every one of the
  /// `restarts` random restarts runs and the plan is never worse than the
  /// same search without the global stage (the bench's "exhaustive"
  /// reference); a patience trades that bound for time.
  int patience = 0;

  // --- Global stage ("sqp" only) ---
  /// A target's first `global_starts` restarts start from sampled
  /// configurations of the robot (a TipTable of `global_samples`
  /// configurations, built once per robot): of the `global_candidates`
  /// samples whose tips lie nearest the target, the ones of lowest cost
  /// c(q), lowest first. They come in addition to the `restarts` random
  /// restarts (and to the cap), which follow: restart global_starts + k
  /// draws initialConfiguration's stream k, exactly the search without the
  /// stage's restart k. The paper method, the reference, has none.
  /// global_samples or global_starts 0: no global stage.
  int global_samples = 16384;
  int global_candidates = 64;
  int global_starts = 2;
  /// The table to seed from, when the caller has one for this robot (read
  /// from a cache, shared by many planners); empty, or one of another
  /// robot or sampling (TipTable::key() differs): the planner builds its
  /// own at construction. Planner::options() holds the table the planner
  /// uses (null without a global stage), so a planner made from them shares it.
  std::shared_ptr<const TipTable> tip_table;

  /// Where the planner may put the entry (CONTRACT section 7: start.region
  /// and start.direction_cone); null, or an EntrySpace that is not free():
  /// the model's base is the entry, exactly as without this option.
  std::shared_ptr<const EntrySpace> entry;

  /// A plan the robot model reports elastically unstable (the cosserat
  /// model: it can snap) counts as valid (CONTRACT section 6). Off by default.
  bool allow_unstable = false;

  // --- Distance fields ("sqp" only) ---
  /// The optimizer's cost sees each mesh, tetmesh and octomap obstacle
  /// through a signed distance field on a grid (geometry::DistanceField),
  /// built once per scene; validation and the reported cost stay exact.
  bool distance_fields = true;
  /// Grid spacing of the fields (cm), and how far they reach beyond each
  /// obstacle's bounds (cm).
  double field_cell = 0.1;
  double field_margin = 1.0;
  /// Most nodes per field (the spacing grows to fit): 4 bytes each.
  int field_max_nodes = 1 << 25;
  /// Folder caching built fields and preprocessed meshes by content
  /// (CACHE/<key>.sdf, CACHE/<key>.mesh; core/disk_cache.h); empty: the
  /// default of whoever builds the fields (the command line's: see
  /// README "Field cache"), else no cache. A scene's value is relative to
  /// the scene's folder.
  std::string field_cache;
  /// false (a scene's `"field_cache": false`): no cache at all, whatever
  /// the default.
  bool use_field_cache = true;

  // --- Parallelism ---
  /// Threads running restarts of one target at once (1: sequential). The
  /// result does not depend on it: restart k starts from its own seed and
  /// the early-stopping rule is applied in restart order.
  int threads = 1;

  // --- Cost barrier ---
  /// Below this signed distance 1/d^2 is continued by its tangent line, so a
  /// point on or inside an obstacle costs a large finite amount that still
  /// grows with penetration (cm).
  double barrier_distance = 0.01;

  // --- Validation ---
  /// Accuracy to which min_clearance is computed (cm; or 0.1 % of its value
  /// where larger); validity itself is certified exactly, not to this accuracy.
  double validation_tolerance = 1e-3;

  // --- Far-field approximation of the cost ("sqp" only) ---
  /// The optimizer's cost counts each cluster of obstacles far from a sample
  /// point as one stand-in (a Barnes-Hut approximation, bounded: see
  /// FarFieldApproximation in cannula/planner/cost.h); validation and the
  /// reported cost stay exact, and so does the paper method (the reference).
  /// Opening criterion (a cluster's spread over its distance; no unit); 0:
  /// off, the cost exact.
  double far_field_opening = 1.0;
  /// Scenes with fewer obstacles keep the exact cost.
  int far_field_min_obstacles = 64;

  /// The paper's defaults converted to a scene whose unit is `unit_in_cm` cm.
  static PlannerOptions forUnits(double unit_in_cm);

  /// Whether time_limit sets a deadline.
  bool hasTimeLimit() const { return time_limit > 0.0 && time_limit < kMaxTimeLimit; }
  /// The cap on restarts in all that max_restarts stands for (>= restarts).
  int restartCap() const;
};

inline PlannerOptions PlannerOptions::forUnits(double unit_in_cm) {
  PlannerOptions o;
  const double s = 1.0 / unit_in_cm;  // scene units per cm
  o.tolerance *= s;
  o.spacing *= s;
  o.straight_initial_length *= s;
  o.mu0 *= unit_in_cm * unit_in_cm * unit_in_cm;
  o.gradient_step *= s;
  o.barrier_distance *= s;
  o.validation_tolerance *= s;
  o.field_cell *= s;
  o.field_margin *= s;
  return o;
}

inline int PlannerOptions::restartCap() const {
  const int automatic = method == Method::kPaper ? restarts : (hasTimeLimit() ? 1000000 : 100);
  const int cap = max_restarts > 0 ? max_restarts : automatic;
  return cap > restarts ? cap : restarts;
}

}  // namespace cannula::planner
