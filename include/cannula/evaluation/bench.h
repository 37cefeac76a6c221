/// @file
/// `cannula bench`: plans every target of a group of scenes with each of a
/// list of methods, one thread per target, sequentially, and summarises wall
/// time per target, success and plan cost per method, with the ratios of the
/// default method to the paper's. Also the generated scenes of the scaling
/// study (number of spheres, triangles, tubes). See docs/bench.md.
///
/// Times are wall-clock (std::chrono::steady_clock) around each
/// Planner::plan() call, validation included; a scene's setup (reading the
/// scene, loading its obstacles, building any acceleration structure: the
/// evaluation::Problem constructor) is timed separately, once per scene and
/// method, and never counted in the time per target. The functions hold no
/// global state; running two benches at once only makes both slower.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "cannula/evaluation/paper_protocol.h"
#include "cannula/evaluation/problem.h"
#include "cannula/evaluation/statistics.h"
#include "cannula/evaluation/witness.h"
#include "cannula/geometry/distance_field.h"

namespace cannula::evaluation {

/// A scene to bench: the file at `path`, or, when `text` is not empty, that
/// scene JSON (then `path` only names it in messages and resolves files).
struct BenchScene {
  std::string path;
  std::string text;
};

/// One method to run on every scene of a group.
struct BenchMethod {
  planner::Method method = planner::Method::kSqp;  ///< planner.method
  /// Targets per scene, the first ones in file order; 0: all.
  std::size_t max_targets = 0;
  /// Per-target wall-clock limit replacing the scene's planner.time_limit (s; 0: none).
  std::optional<double> time_limit;
  /// The quality reference ("sqp" only): every one of the scene's
  /// planner.restarts random restarts runs (patience 0, max_restarts =
  /// restarts), without the global stage: NLopt's SLSQP run exhaustively.
  bool exhaustive = false;

  /// "sqp", "paper", or "sqp-exhaustive".
  std::string label() const;
};

/// One plan() call.
struct BenchTarget {
  std::size_t scene = 0;   ///< index into the group's scenes
  std::size_t target = 0;  ///< index into that scene's targets
  bool success = false;    ///< PlanResult::success(): certified valid
  /// The time limit cut the run short: a failure whose reason is the limit,
  /// or any run that lasted the limit (a valid plan found before the limit
  /// ran out is still a success, as the planner certifies it).
  bool limit_hit = false;
  double time_s = 0.0;  ///< wall time of plan()
  double cost = 0.0;    ///< plan cost (NaN when no attempt)
  std::string reason;   ///< why it failed; empty on success
  Eigen::VectorXd q;    ///< the plan or best attempt (size 0 when none)
};

/// Summary of a list of plan() calls.
struct BenchStats {
  std::size_t targets = 0;
  std::size_t successes = 0;
  std::size_t limit_hits = 0;      ///< targets whose run the limit cut short
  std::size_t limit_failures = 0;  ///< of them, those without a valid plan
  double success_rate = 0.0;       ///< successes / targets, in [0, 1] (0 without targets)
  /// Over every call, successful or not (s); NaN without targets.
  double median_s = 0.0, mean_s = 0.0, min_s = 0.0, max_s = 0.0;
  /// Median cost over the successful plans; NaN without any.
  double median_cost = 0.0;
};

BenchStats benchStats(const std::vector<BenchTarget>& targets);

/// One method on one group.
struct BenchMethodRun {
  BenchMethod spec;
  std::vector<double> setup_s;  ///< per scene: Problem construction (scene read included)
  /// Per scene: growth of the peak resident memory while the Problem was
  /// built, MiB (Linux: VmHWM reset through /proc/self/clear_refs before the
  /// build, minus VmRSS then; NaN where that is unavailable). Approximate:
  /// memory the allocator kept from earlier scenes is reused unseen.
  std::vector<double> setup_peak_mib;
  /// Per scene: the distance fields its Problem built or read from the cache
  /// (Problem::fields; none for "paper" or without file-backed obstacles).
  std::vector<std::vector<geometry::DistanceFieldInfo>> fields;
  std::vector<BenchTarget> targets;
  BenchStats stats;
};

/// numerator / denominator of median time, mean time and median cost; NaN
/// where a side is NaN or the denominator is 0.
struct BenchRatios {
  double median_time = 0.0, mean_time = 0.0, median_cost = 0.0;
};
BenchRatios benchRatios(const BenchStats& numerator, const BenchStats& denominator);

/// One target's witness search (cannula bench --witness).
struct BenchWitnessTarget {
  std::size_t scene = 0;   ///< index into the group's scenes
  std::size_t target = 0;  ///< index into that scene's targets
  WitnessVerdict verdict = WitnessVerdict::kNoSampleNear;
  std::size_t candidates = 0, refined = 0;
  double time_s = 0.0;  ///< wall time of the search (the target's share of a parallel run)
  std::string summary;  ///< WitnessResult::summary
};

/// The witness run of a group: the targets its default method planned.
struct BenchWitness {
  bool ran = false;
  WitnessOptions options;
  std::size_t samples = 0;      ///< configurations sampled per scene
  std::vector<double> setup_s;  ///< per scene: Problem and sampling
  std::vector<double> scene_s;  ///< per scene: wall time of the targets' searches
  std::vector<BenchWitnessTarget> targets;
};

/// A group of scenes benched with the same methods.
struct BenchGroup {
  std::string name;  ///< "paper protocol", a scene name, "spheres 60", ...
  std::string kind;  ///< "protocol", "anatomy" or "scaling"
  /// Scaling rows: "spheres", "triangles" or "tubes" and the nominal value
  /// (6, 60, 600; 20000, ...; 3, 5). Empty / 0 otherwise.
  std::string dimension;
  long value = 0;
  std::vector<std::string> scene_names;    ///< the scenes' `name`s
  std::vector<std::size_t> scene_targets;  ///< targets each scene has
  std::size_t obstacles = 0;               ///< of the first scene
  long triangles = 0;                      ///< of the first scene (generated meshes only)
  std::size_t tubes = 0;                   ///< of the first scene
  std::vector<BenchMethodRun> methods;
  BenchWitness witness;  ///< filled by runBenchWitness
  /// Model comparison rows (kind "models"): the scenes' robot.model, and,
  /// per target the circular model's first method planned with an attempt,
  /// how far that plan's tube values put this model's tip from the target
  /// (scene units; replayCircularPlans). Empty for the circular row itself.
  std::string model;
  std::vector<double> replay_miss;
};

/// Progress lines (one per scene and method), for standard error.
using BenchLog = std::function<void(const std::string& line)>;

/// Runs `methods` in order on every scene of the group: for each method and
/// scene, builds a Problem from the scene with planner.method = the method,
/// planner.threads = 1 and the method's time limit, then plans the first
/// max_targets targets (io::batchTargets) one after the other. Throws
/// cannula::InputError on a bad scene or one without targets. `problem`
/// says how each Problem is built (its field cache).
BenchGroup runBenchGroup(const std::string& name, const std::string& kind,
                         const std::vector<BenchScene>& scenes,
                         const std::vector<BenchMethod>& methods, const BenchLog& log = {},
                         const ProblemOptions& problem = {});

/// Per-target cost ratios of `run` to `reference` over the targets both
/// planned validly: how much better or worse `run`'s plans are.
struct BenchQuality {
  std::size_t paired = 0;  ///< targets both planned validly
  /// Targets `reference` planned validly and `run` did not (or did not run).
  std::size_t run_missed = 0;
  double median_ratio = 0.0;  ///< median of run cost / reference cost (NaN: none paired)
  /// Median cost of `run` over median cost of `reference`, both over the
  /// paired targets (NaN: none paired).
  double median_cost_ratio = 0.0;
  double worst_ratio = 0.0;                       ///< the largest ratio (NaN: none paired)
  std::size_t worst_scene = 0, worst_target = 0;  ///< where the largest ratio is
  std::size_t above = 0;                          ///< targets whose ratio exceeds `bound`
  double bound = 1.05;
};
BenchQuality benchQuality(const BenchMethodRun& run, const BenchMethodRun& reference,
                          double bound = 1.05);
/// The reachability witness (witness.h) on every target the group's first
/// method (the default) planned, scene by scene, each Problem built with
/// method "sqp" (its distance fields feed the witness's cost; validation is
/// exact). Fills group.witness. Throws cannula::InputError on a bad scene.
void runBenchWitness(BenchGroup& group, const std::vector<BenchScene>& scenes,
                     const WitnessOptions& options, const BenchLog& log = {},
                     const ProblemOptions& problem = {});

/// Stats of `run` restricted to the (scene, target) pairs `reference` ran:
/// the fair basis for ratios when the reference ran fewer targets.
BenchStats pairedStats(const BenchMethodRun& run, const BenchMethodRun& reference);

/// Fills physical.replay_miss: each attempt of circular's first method
/// (its q: exposed lengths and rotations) evaluated by the kinematic model
/// of the matching scene of `physical_scenes` (same targets, in order), as
/// |tip - target|. The error a user of the simplified model would see on
/// the physical robot. Throws cannula::InputError on a bad scene.
void replayCircularPlans(BenchGroup& physical, const BenchGroup& circular,
                         const std::vector<BenchScene>& physical_scenes);

// --- Scenes ------------------------------------------------------------------

/// The paper protocol's environments as in-memory scenes (evaluation::paperSceneJson).
std::vector<BenchScene> paperProtocolScenes(const evaluation::PaperProtocolOptions& options);

/// Options of the scaling scenes. Each row uses environments 0..environments-1
/// of the paper protocol's random streams (seed), `targets` each.
struct ScalingOptions {
  std::uint64_t seed = 1;
  int environments = 2;
  int targets = 10;
};

/// The paper protocol's environment generator with `spheres` spheres whose
/// radii are the paper's [1, 2.5] cm scaled by (spheres / 6)^(-1/3), so the
/// expected occupied volume stays that of 6 paper spheres; centres, keep-out
/// around the start, target box and target rejection as in the paper. With
/// 6 spheres it is exactly evaluation::paperEnvironments(seed)[environment]. It is
/// evaluation::paperEnvironments with PaperProtocolOptions::spheres, environment 0..25.
evaluation::PaperEnvironment scaledPaperEnvironment(std::uint64_t seed, int environment,
                                                    int spheres, int targets);

/// Scene JSON (cm) of `env` with `tube_radii` (radius of curvature of each
/// tube, outermost first, max_length 20 cm each) and either its analytic
/// spheres or, when `mesh_files` is not empty, one "mesh" obstacle per sphere
/// naming mesh_files[s] (relative to the scene's folder). The planner block
/// is the paper protocol's (method "paper"; the bench overrides it).
std::string scalingSceneJson(const evaluation::PaperEnvironment& env, std::uint64_t seed,
                             const std::vector<double>& tube_radii,
                             const std::vector<std::string>& mesh_files = {});

/// One scaling row's scenes. "spheres": scaledPaperEnvironment with `value`
/// spheres, analytic; "triangles": the 6-sphere paper environments with each
/// sphere written to `dir` as a binary STL geometry::sphereMesh, about value / 6
/// triangles each; "tubes": the 6-sphere environments with 3 tubes
/// (r = 10, 5, 2 cm) or 5 tubes (r = 16, 10, 5, 3.5, 2 cm). Scene files go
/// to `dir` too (created if missing). `triangles_out`: total triangles of
/// the first scene. Throws InputError on an unknown dimension or value.
std::vector<BenchScene> scalingScenes(const std::string& dimension, long value,
                                      const ScalingOptions& options, const std::string& dir,
                                      long* triangles_out = nullptr);

/// Tube radii of the tubes row: 3 -> {10, 5, 2}, 5 -> {16, 10, 5, 3.5, 2} (cm).
std::vector<double> scalingTubeRadii(int tubes);

// --- Reports -----------------------------------------------------------------

/// The text tables (see docs/bench.md). `default_method` / `reference_method`
/// name the methods whose ratio each group prints (when it ran both).
std::string benchText(const std::vector<BenchGroup>& groups, planner::Method default_method,
                      planner::Method reference_method = planner::Method::kPaper);

/// The same numbers as JSON (full precision; null for NaN).
std::string benchJson(const std::vector<BenchGroup>& groups, planner::Method default_method,
                      planner::Method reference_method = planner::Method::kPaper);

}  // namespace cannula::evaluation
