#include "cannula/planner/planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <vector>

#include "cannula/core/math.h"
#include "cannula/planner/entry_space.h"
#include "cannula/planner/validation.h"
#include "restart_schedule.h"
#include "solvers.h"

namespace cannula::planner {

namespace {

// Uniform in [0, 1) from the top 53 bits: the same on every standard library,
// unlike std::uniform_real_distribution.
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

std::string formatSeconds(double s) {
  std::ostringstream out;
  out << s;
  return out.str();
}

struct Attempt {
  Eigen::VectorXd q;
  ValidationReport report;
  double cost = 0.0;
  // A free entry's pose and the model based there; null: the planner's model.
  std::optional<EntryPose> pose;
  std::shared_ptr<const kinematics::KinematicModel> model;
};

// A failed attempt is better when it reaches the target (then: more
// clearance), else when its tip is closer.
bool betterFailure(const Attempt& a, const Attempt& b) {
  if (a.report.tip_ok != b.report.tip_ok) return a.report.tip_ok;
  if (a.report.tip_ok) return a.report.min_clearance > b.report.min_clearance;
  return a.report.tip_error < b.report.tip_error;
}

}  // namespace

Eigen::VectorXd initialConfiguration(const kinematics::KinematicModel& model,
                                     const PlannerOptions& options, int restart) {
  // One stream per restart, so restart k does not depend on how many draws the
  // restarts before it used.
  std::seed_seq seq{static_cast<std::uint32_t>(options.seed & 0xffffffffu),
                    static_cast<std::uint32_t>(options.seed >> 32),
                    static_cast<std::uint32_t>(restart)};
  std::mt19937_64 rng(seq);
  // Restarts past the minimum that are odd-numbered beyond it spread wider:
  // lengths up to twice the paper's range (within max_length).
  const bool wide = restart >= options.restarts && (restart - options.restarts) % 2 == 1;
  Eigen::VectorXd q(static_cast<Eigen::Index>(model.dof()));
  for (std::size_t i = 0; i < model.tubeCount(); ++i) {
    const kinematics::Tube& tube = model.tube(i);
    double range = tube.curvature > 0.0
                       ? tube.radiusOfCurvature()
                       : std::min(tube.max_length, options.straight_initial_length);
    if (wide) range = std::min(tube.max_length, 2.0 * range);
    const double l = uniform01(rng) * range;
    kinematics::length(q, i) = std::min(std::max(l, tube.min_length), tube.max_length);
    kinematics::rotation(q, i) = uniform01(rng) * kTwoPi;
  }
  model.project(q);  // onto the model's linear constraints, if any
  return q;
}

Planner::Planner(const kinematics::KinematicModel& model, const geometry::ObstacleSet& obstacles,
                 double clearance, PlannerOptions options)
    : Planner(model, obstacles, obstacles, clearance, std::move(options)) {}

Planner::Planner(const kinematics::KinematicModel& model, const geometry::ObstacleSet& obstacles,
                 const geometry::ObstacleSet& cost_obstacles, double clearance,
                 PlannerOptions options)
    : model_(model),
      obstacles_(obstacles),
      cost_obstacles_(cost_obstacles),
      clearance_(clearance),
      options_(std::move(options)) {
  if (cost_obstacles.size() != obstacles.size())
    throw std::invalid_argument("Planner: cost_obstacles must stand one for one for obstacles");
  if (usesGlobalStage(options_)) {
    const TipTableOptions table = tipTableOptions(options_);
    if (options_.tip_table != nullptr &&
        options_.tip_table->key() == TipTable::keyFor(model_, table))
      tip_table_ = options_.tip_table;
    else
      tip_table_ = std::make_shared<const TipTable>(
          TipTable::build(model_, table, std::max(1, options_.threads)));
  }
  // options() carries the table in use, so plannerWith(options()) shares it.
  options_.tip_table = tip_table_;
}

bool usesGlobalStage(const PlannerOptions& options) {
  return options.method == Method::kSqp && options.global_samples > 0 && options.global_starts > 0;
}

TipTableOptions tipTableOptions(const PlannerOptions& options) {
  TipTableOptions t;
  t.samples = options.global_samples;
  t.straight_length = options.straight_initial_length;
  return t;
}

FarFieldApproximation Planner::farField() const {
  if (options_.method == Method::kPaper) return FarFieldApproximation{};
  return FarFieldApproximation{
      options_.far_field_opening,
      static_cast<std::size_t>(std::max(options_.far_field_min_obstacles, 0))};
}

std::vector<Eigen::VectorXd> Planner::globalStarts(const Eigen::Vector3d& target_W) const {
  if (tip_table_ == nullptr) return {};
  const CostFunction cost(model_, cost_obstacles_, options_.spacing, options_.barrier_distance,
                          farField());
  return globalStarts(target_W, cost);
}

std::vector<Eigen::VectorXd> Planner::globalStarts(const Eigen::Vector3d& target_W,
                                                   const CostFunction& cost,
                                                   std::vector<std::size_t>* rest) const {
  std::vector<Eigen::VectorXd> starts;
  if (tip_table_ == nullptr || !target_W.allFinite()) return starts;
  // The cost's model: the planner's, or one based at a free entry's pose.
  const kinematics::BasePose& base = cost.model().base();
  const Eigen::Vector3d target_B = base.R_WB.transpose() * (target_W - base.p_WB);
  std::vector<std::size_t> near;
  tip_table_->nearest(
      target_B,
      static_cast<std::size_t>(std::max(options_.global_candidates, options_.global_starts)), near);
  // The optimizer's cost of each candidate. Only the n cheapest are kept, so
  // a candidate's sum stops once it exceeds the n-th cheapest so far (it
  // could not be kept): the same n, in the same order, as summing them all.
  const std::size_t n = std::min(near.size(), static_cast<std::size_t>(options_.global_starts));
  CostFunction::Workspace workspace = cost.makeWorkspace();
  std::vector<std::pair<double, std::size_t>> ranked;
  ranked.reserve(near.size());
  std::vector<double> cheapest;  // the n smallest finite costs so far, ascending
  for (const std::size_t i : near) {
    const double bound =
        cheapest.size() < n ? std::numeric_limits<double>::infinity() : cheapest.back();
    const double c = cost.costAtMost(tip_table_->configuration(i), bound, workspace);
    ranked.emplace_back(std::isfinite(c) ? c : std::numeric_limits<double>::infinity(), i);
    if (!std::isfinite(c) || n == 0) continue;
    cheapest.insert(std::upper_bound(cheapest.begin(), cheapest.end(), c), c);
    if (cheapest.size() > n) cheapest.pop_back();
  }
  std::sort(ranked.begin(), ranked.end());
  for (std::size_t k = 0; k < n; ++k) starts.push_back(tip_table_->configuration(ranked[k].second));
  if (rest != nullptr) {
    const auto kept = [&](std::size_t i) {
      return std::any_of(ranked.begin(), ranked.begin() + static_cast<long>(n),
                         [i](const std::pair<double, std::size_t>& r) { return r.second == i; });
    };
    for (const std::size_t i : near)
      if (!kept(i)) rest->push_back(i);
  }
  return starts;
}

namespace {

// Seconds on the options' clock (std::chrono::steady_clock by default).
std::function<double()> clockOf(const PlannerOptions& options) {
  if (options.clock) return options.clock;
  return [] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
  };
}

// One restart's work as the stopping rule and the selection see it.
struct Slot {
  bool done = false;
  bool checked = false;  // validity known (report valid)
  Attempt attempt;
  long evaluations = 0;
  bool timed_out = false;
};

// What one target's restarts share: the optimizer's cost and context, the
// validation options, the method's local solver.
struct Search {
  const kinematics::KinematicModel& model;
  const geometry::ObstacleSet& obstacles;  // exact: validation
  const Eigen::Vector3d& target;
  const PlannerOptions& options;
  const CostFunction& cost;
  const detail::SolveContext& context;
  ValidationOptions full;     // reports clearance to validation_tolerance
  ValidationOptions certify;  // decides validity only
  bool paper;
  // Restarts [0, seeds.size()) start from these (the global stage), restart
  // r past them from initialConfiguration's stream r.
  std::vector<Eigen::VectorXd> seeds;
  // The global stage's table and the indices of its other candidates, for
  // restarts past the minimum (startOf).
  const TipTable* table = nullptr;
  std::vector<std::size_t> later;
  // A free entry (null: fixed). Restart r then runs at entry->pose(seed, r),
  // on a model based there, its global start ranked by globalStartsFor.
  const EntrySpace* entry = nullptr;
  FarFieldApproximation far_field;
  std::function<std::vector<Eigen::VectorXd>(const CostFunction&)> global_starts_for;
};

const kinematics::KinematicModel& modelOf(const Search& search, const Attempt& attempt) {
  return attempt.model != nullptr ? *attempt.model : search.model;
}

// The random stream of restart r: the seeded restarts come first, in
// addition to the random ones, so restart seeds.size() + k is exactly the
// search without a global stage's restart k.
int streamOf(const Search& search, int r) { return r - static_cast<int>(search.seeds.size()); }

// Restarts past the minimum (no valid plan among the first seeds +
// restarts) take the global stage's other candidates and random streams in
// turn (detail::extendedStart). Of a model that can snap, the candidates
// are stable configurations near the target, where random ones mostly snap.
Eigen::VectorXd startOf(const Search& search, int r) {
  const int seeded = static_cast<int>(search.seeds.size());
  if (r < seeded) return search.seeds[static_cast<std::size_t>(r)];
  const int minimum = seeded + search.options.restarts;
  const int later = static_cast<int>(search.later.size());
  if (r < minimum || later == 0)
    return initialConfiguration(search.model, search.options, streamOf(search, r));
  const detail::ExtendedStart start =
      detail::extendedStart(r - minimum, later, search.options.restarts);
  if (start.candidate >= 0)
    return search.table->configuration(search.later[static_cast<std::size_t>(start.candidate)]);
  return initialConfiguration(search.model, search.options, start.stream);
}

// Local solves a free entry's restart spends moving the entry (see
// freeEntryRestart), beyond its first.
constexpr int kEntryMoveSolves = 16;

// A solve of the tube variables at a held entry pose: the model based there,
// its cost on the same obstacles, the same bounds; validated in full, so
// trials at different poses compare.
struct Trial {
  Attempt attempt;
  long evaluations = 0;
  bool timed_out = false;
};

// `incumbent`: the best trial so far (null for the first). A trial that
// costs no less than a valid incumbent cannot replace it (betterTrial), so
// it is not validated (left invalid, its report empty).
Trial solveAt(const Search& search, const EntryPose& pose, Eigen::VectorXd q0, int r,
              const Attempt* incumbent = nullptr) {
  std::shared_ptr<const kinematics::KinematicModel> model =
      search.model.withBase(search.entry->base(pose));
  if (model == nullptr)
    throw std::invalid_argument(std::string("a free entry needs a robot model that can move its "
                                            "base; model '") +
                                search.model.name() + "' cannot");
  const CostFunction cost(*model, search.cost.obstacles(), search.options.spacing,
                          search.options.barrier_distance, search.far_field);
  detail::SolveContext context{*model,
                               cost,
                               search.context.bounds,
                               search.target,
                               search.options,
                               search.context.now,
                               search.context.deadline};
  if (q0.size() == 0 && r < static_cast<int>(search.seeds.size()) && search.global_starts_for) {
    const std::vector<Eigen::VectorXd> starts = search.global_starts_for(cost);
    if (!starts.empty()) q0 = starts.front();
  }
  if (q0.size() == 0) q0 = initialConfiguration(*model, search.options, streamOf(search, r));
  detail::SolveOutcome solved =
      (search.paper ? &detail::paperSolve : &detail::sqpSolve)(context, std::move(q0));
  Trial t;
  t.evaluations = solved.evaluations;
  t.timed_out = solved.timed_out || context.pastDeadline();
  t.attempt.q = std::move(solved.q);
  t.attempt.cost = cost.cost(t.attempt.q);
  if (incumbent == nullptr || !incumbent->report.valid || t.attempt.cost < incumbent->cost)
    t.attempt.report = validate(*model, search.obstacles, t.attempt.q, search.target, search.full);
  t.attempt.pose = pose;
  t.attempt.model = std::move(model);
  return t;
}

// Valid before invalid, then lower cost; two failures by betterFailure.
bool betterTrial(const Attempt& a, const Attempt& b) {
  if (a.report.valid != b.report.valid) return a.report.valid;
  if (a.report.valid) return a.cost < b.cost;
  return betterFailure(a, b);
}

// A free entry's restart r: the tubes solved at the restart's pose
// (EntrySpace::pose), then the entry moved with them by a compass search
// over EntrySpace's moves: each coordinate stepped both ways, the tubes
// re-solved from the best configuration so far at the moved pose, the
// first better trial taken; a sweep without one halves the steps. At most
// kEntryMoveSolves further solves, stopped by the deadline. Deterministic:
// a function of the seed and r. A seeded restart r starts at pose r, a
// random one at the pose of its stream (streamOf), so random restart
// seeds + k is the search without the global stage's restart k.
void freeEntryRestart(const Search& search, int r, Slot& slot) {
  const EntrySpace& entry = *search.entry;
  const int pose = r < static_cast<int>(search.seeds.size()) ? r : streamOf(search, r);
  Trial best = solveAt(search, entry.pose(search.options.seed, pose), Eigen::VectorXd(), r);
  long evaluations = best.evaluations;
  bool timed_out = best.timed_out;
  const int moves = entry.moveCount();
  std::vector<double> step(static_cast<std::size_t>(moves));
  for (int k = 0; k < moves; ++k) step[static_cast<std::size_t>(k)] = entry.initialStep(k);
  int solves = 0, halvings = 0;
  while (moves > 0 && solves < kEntryMoveSolves && !timed_out && halvings < 4) {
    bool improved = false;
    for (int k = 0; k < moves && !improved && solves < kEntryMoveSolves && !timed_out; ++k) {
      for (const double sign : {1.0, -1.0}) {
        if (solves >= kEntryMoveSolves || timed_out) break;
        const EntryPose& at = *best.attempt.pose;
        const EntryPose next = entry.moved(at, k, sign * step[static_cast<std::size_t>(k)]);
        if ((next.position - at.position).norm() <= entry.positionTolerance() &&
            (next.direction - at.direction).norm() <= EntrySpace::kAngleTolerance)
          continue;  // the projection left it where it was
        Trial trial = solveAt(search, next, best.attempt.q, r, &best.attempt);
        ++solves;
        evaluations += trial.evaluations;
        timed_out = timed_out || trial.timed_out;
        if (betterTrial(trial.attempt, best.attempt)) {
          best = std::move(trial);
          improved = true;
          break;
        }
      }
    }
    if (!improved) {
      for (double& s : step) s *= 0.5;
      ++halvings;
    }
  }
  slot.attempt = std::move(best.attempt);
  slot.evaluations = evaluations;
  slot.timed_out = timed_out;
  slot.checked = true;
}

// Restart r from its own initial configuration: solved, costed, and (the
// paper method, the reference) validated in full.
Slot runRestart(const Search& search, int r) {
  Slot slot;
  const auto solve = search.paper ? &detail::paperSolve : &detail::sqpSolve;
  if (search.entry == nullptr) {
    detail::SolveOutcome solved = solve(search.context, startOf(search, r));
    slot.evaluations = solved.evaluations;
    slot.timed_out = solved.timed_out || search.context.pastDeadline();
    slot.attempt.q = std::move(solved.q);
    slot.attempt.cost = search.cost.cost(slot.attempt.q);
  } else {
    freeEntryRestart(search, r, slot);
  }
  if (search.paper && !slot.checked) {
    slot.attempt.report =
        validate(search.model, search.obstacles, slot.attempt.q, search.target, search.full);
    slot.checked = true;
  }
  slot.done = true;
  return slot;
}

// Applies the stopping rule to the finished restarts in order. The other
// methods validate lazily: a restart is checked only when its cost beats the
// best valid plan so far (else it could not be chosen), and only to decide
// validity. Under the caller's lock.
void judgeFinished(const Search& search, std::vector<Slot>& slots,
                   detail::RestartSchedule& schedule) {
  while (schedule.open() && static_cast<std::size_t>(schedule.decided()) < slots.size() &&
         slots[static_cast<std::size_t>(schedule.decided())].done) {
    Slot& slot = slots[static_cast<std::size_t>(schedule.decided())];
    if (!slot.checked && schedule.wouldImprove(slot.attempt.cost)) {
      slot.attempt.report = validate(modelOf(search, slot.attempt), search.obstacles,
                                     slot.attempt.q, search.target, search.certify);
      slot.checked = true;
    }
    schedule.record(slot.checked && slot.attempt.report.valid, slot.attempt.cost, slot.timed_out);
  }
}

// Runs restarts on `threads` workers, each taking the next restart index,
// until the schedule's end; returns the slots, of which [0, schedule.end())
// count. Each worker runs one restart at a time, so at most threads - 1
// restarts past the decided end are wasted (and discarded).
std::vector<Slot> runRestarts(const Search& search, detail::RestartSchedule& schedule) {
  std::vector<Slot> slots(static_cast<std::size_t>(schedule.end()));
  std::mutex mutex;
  int next = 0;  // next restart to hand out
  std::exception_ptr failure;
  auto worker = [&]() {
    for (;;) {
      // Asked outside the lock: the hook may wait (the Python module's takes the GIL).
      const bool cancelled = search.options.cancel && search.options.cancel();
      int r;
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (failure || next >= schedule.end()) return;
        if (cancelled) {
          failure = std::make_exception_ptr(Cancelled());
          return;
        }
        r = next++;
        if (static_cast<std::size_t>(r) >= slots.size())
          slots.resize(static_cast<std::size_t>(r) + 1);
        if (search.options.on_restart) search.options.on_restart(r, schedule.end());
      }
      try {
        Slot slot = runRestart(search, r);
        std::lock_guard<std::mutex> lock(mutex);
        slots[static_cast<std::size_t>(r)] = std::move(slot);
        judgeFinished(search, slots, schedule);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!failure) failure = std::current_exception();
        return;
      }
    }
  };
  const int threads = std::max(1, std::min(search.options.threads, schedule.cap()));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
  return slots;
}

// The counted restarts' tallies and outcomes in `result`, and the plan to
// report: the valid plan of lowest cost, else the best failure (see
// betterFailure), else none.
struct Selection {
  bool have_valid = false;
  bool have_attempt = false;
  Attempt best_valid;
  Attempt best_failed;
  bool timed_out = false;
  Attempt* chosen() { return have_valid ? &best_valid : (have_attempt ? &best_failed : nullptr); }
};

Selection selectPlan(const Search& search, std::vector<Slot>& slots, int end, PlanResult& result) {
  Selection s;
  for (int r = 0; r < end; ++r) {
    Slot& slot = slots[static_cast<std::size_t>(r)];
    const Attempt& attempt = slot.attempt;
    result.evaluations += slot.evaluations;
    s.timed_out = s.timed_out || slot.timed_out;
    ++result.restarts;
    if (slot.checked) ++result.checked_restarts;
    result.outcomes.push_back(
        {attempt.q, attempt.report.valid, slot.checked, attempt.cost,
         (modelOf(search, attempt).tip(attempt.q) - search.target).norm(),
         slot.checked ? attempt.report.min_clearance : std::numeric_limits<double>::quiet_NaN()});
    if (!slot.checked) continue;
    if (attempt.report.valid) {
      ++result.valid_restarts;
      if (!s.have_valid || attempt.cost < s.best_valid.cost) s.best_valid = attempt;
      s.have_valid = true;
    } else if (!s.have_attempt || betterFailure(attempt, s.best_failed)) {
      s.best_failed = attempt;
      s.have_attempt = true;
    }
  }
  return s;
}

// Why no valid plan was found: how many restarts ran and what stopped them.
std::string failureReason(const PlannerOptions& options, int restarts, int minimum, bool timed_out,
                          const Attempt* best) {
  const std::string past =
      restarts > minimum ? " (none of the first " + std::to_string(minimum) + " valid)" : "";
  const std::string ran =
      timed_out ? "time limit of " + formatSeconds(options.time_limit) + " s reached after " +
                      std::to_string(restarts) +
                      (restarts > minimum ? " restarts" + past
                                          : " of " + std::to_string(minimum) + " restarts")
                : "no valid plan in " + std::to_string(restarts) + " restarts" + past;
  return best == nullptr ? ran : ran + "; best attempt: " + best->report.reason;
}

}  // namespace

PlanResult Planner::plan(const Eigen::Vector3d& target_W) const {
  const std::function<double()> now = clockOf(options_);
  const double started = now();
  PlanResult result;
  result.method = options_.method;
  result.model = model_.name();
  result.target = target_W;

  const bool paper = options_.method == Method::kPaper;
  // The optimizer's cost: exact for the paper method (the reference), else on
  // the stand-ins (distance fields) when given. The reported cost is exact.
  const geometry::ObstacleSet& optimized = paper ? obstacles_ : cost_obstacles_;
  // The sqp method's cost may approximate far obstacles (PlannerOptions far_field_*).
  const CostFunction cost(model_, optimized, options_.spacing, options_.barrier_distance,
                          farField());
  const Bounds bounds = detail::configurationBounds(model_);
  detail::SolveContext context{model_, cost, bounds, target_W, options_, now, std::nullopt};
  if (options_.hasTimeLimit()) context.deadline = started + options_.time_limit;
  Search search{model_, obstacles_, target_W, options_, cost,    context, {}, {},
                paper,  {},         nullptr,  {},       nullptr, {},      {}};
  if (!paper && tip_table_ != nullptr) {
    search.seeds = globalStarts(target_W, cost, &search.later);
    search.table = tip_table_.get();
  }
  search.full.tolerance = options_.tolerance;
  search.full.clearance = clearance_;
  search.full.accuracy = options_.validation_tolerance;
  search.full.require_stable = !options_.allow_unstable;
  const bool free_entry = options_.entry != nullptr && options_.entry->free();
  if (free_entry) {
    search.entry = options_.entry.get();
    search.far_field = farField();
    search.full.entry = search.entry;
    if (!paper && tip_table_ != nullptr)
      search.global_starts_for = [this, &target_W](const CostFunction& c) {
        return globalStarts(target_W, c);
      };
  }
  search.certify = search.full;
  search.certify.certify_only = true;

  // Restarts [0, seeds + restarts) always count; the paper method, the
  // reference, never stops early (patience 0) and validates every restart
  // in full. The global stage's restarts come first, in addition to the
  // `restarts` random ones; the cap counts them all.
  const int seeded = static_cast<int>(search.seeds.size());
  detail::RestartSchedule schedule(seeded + options_.restarts,
                                   std::max(options_.restartCap(), seeded + options_.restarts),
                                   paper ? 0 : options_.patience);
  std::vector<Slot> slots = runRestarts(search, schedule);
  Selection selection = selectPlan(search, slots, schedule.end(), result);

  Attempt* chosen = selection.chosen();
  if (chosen != nullptr) {
    const kinematics::KinematicModel& chosen_model = modelOf(search, *chosen);
    if (!paper) {
      // The lazy checks only decided validity: report the chosen plan's
      // clearance to accuracy (the verdict is the same), and its exact cost.
      chosen->report = validate(chosen_model, obstacles_, chosen->q, target_W, search.full);
      // Stand-ins or the far-field approximation were used.
      if (optimized.obstacles() != obstacles_.obstacles() || cost.approximates())
        chosen->cost =
            CostFunction(chosen_model, obstacles_, options_.spacing, options_.barrier_distance)
                .cost(chosen->q);
    }
    if (chosen->pose) {
      result.start_position = chosen->pose->position;
      result.start_direction = chosen->pose->direction;
    }
    result.q = chosen->q;
    result.translations = chosen_model.translations(result.q);
    result.stable = chosen->report.stable;
    result.tip = chosen->report.tip;
    result.tip_error = chosen->report.tip_error;
    result.cost = chosen->cost;
    result.min_clearance = chosen->report.min_clearance;
    result.closest_obstacle = chosen->report.closest_obstacle;
  }
  result.timed_out = selection.timed_out;
  if (selection.have_valid && chosen->report.valid) {
    result.status = PlanStatus::kSuccess;
  } else {
    result.status = PlanStatus::kFailed;
    result.reason =
        failureReason(options_, result.restarts, schedule.minimum(), selection.timed_out, chosen);
  }
  result.time_s = now() - started;
  return result;
}

}  // namespace cannula::planner
