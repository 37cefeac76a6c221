/// @file
/// The reachability witness: an exhaustive, planner-independent search for
/// any valid plan of a target (`cannula bench --witness`, docs/bench.md), so
/// that targets split into reachable (a plan planner::validate() calls valid
/// is in hand) and unreachable as far as known.
///
/// It uses only the kinematic model (tip, tipAndJacobian), planner::CostFunction
/// and planner::validate(); it never calls the Planner, whose referee it is.
/// Per scene it samples a large deterministic set of configurations (a
/// digit-scrambled Halton sequence over lengths in [min_length, max_length]
/// and rotations in [0, 2 pi)) and computes their tips once. Per target, the
/// samples whose tips lie nearest the target (at most `candidates`, within
/// `radius`) are ordered by their obstacle cost, lowest first, and each is
/// refined locally: damped least squares drives the tip onto the target while
/// the obstacle cost descends in the tip Jacobian's null space; whenever the
/// tip is within tolerance, validate() decides. The first valid plan is the
/// witness.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "cannula/evaluation/problem.h"
#include "cannula/kinematics/kinematic_model.h"
#include "cannula/planner/validation.h"

namespace cannula::evaluation {

struct WitnessOptions {
  /// Scrambles the Halton sequence; a given seed gives the same samples,
  /// candidates and verdicts for any thread count (unless `time_limit` runs out).
  std::uint64_t seed = 1;
  /// Configurations sampled per scene; 0: 2^20 up to 3 tubes, 4x per extra
  /// tube, at most 2^24.
  std::size_t samples = 0;
  /// At most this many candidates (nearest sampled tips) refined per target.
  std::size_t candidates = 2000;
  /// Only samples whose tip lies within this distance of the target (scene
  /// units); 0: a quarter of the summed sampled length ranges.
  double radius = 0.0;
  /// Wall-clock budget per target (s); 0: none. When it runs out the verdict
  /// is kBudget and determinism is lost for that target.
  double time_limit = 120.0;
  /// Refinement iterations per candidate at most.
  int iterations = 150;
  /// Threads for the tips and the targets; 0: std::thread::hardware_concurrency().
  int threads = 0;
};

enum class WitnessVerdict {
  kReachable,            ///< a valid plan was found
  kNoSampleNear,         ///< no sampled tip within `radius`: out of reach as far as known
  kCandidatesExhausted,  ///< every candidate was refined, none gave a valid plan
  kBudget,               ///< the time limit ran out first
};

/// "reachable", "no sample near", "candidates exhausted", "budget".
const char* witnessVerdictName(WitnessVerdict verdict);

struct WitnessResult {
  WitnessVerdict verdict = WitnessVerdict::kNoSampleNear;
  bool reachable() const { return verdict == WitnessVerdict::kReachable; }
  /// The witness (valid per validate() with the scene's options); empty when
  /// not reachable.
  kinematics::Configuration q;
  /// validate() of q (full, not certify-only) when reachable.
  planner::ValidationReport report;
  std::size_t candidates = 0;  ///< samples within the radius kept as candidates
  std::size_t refined = 0;     ///< of them, refined (the witness's included)
  double nearest = 0.0;        ///< distance of the nearest sampled tip (scene units)
  double time_s = 0.0;         ///< wall time of the search for this target
  /// One line: "witness from candidate 3 of 2000" or why there is none.
  std::string summary;
};

/// The witness search of one scene. Holds references into `problem`, which
/// must outlive it. Construction samples the configurations and their tips
/// (the expensive part shared by every target). find() is const and thread
/// safe.
class Witness {
 public:
  /// Uses problem.model, problem.obstacles (validation) and
  /// problem.cost_obstacles (the descended cost), the scene's clearance,
  /// planner.tolerance, planner.spacing and planner.barrier_distance. A
  /// tube whose max_length is unbounded is sampled up to min_length + twice
  /// the largest distance from the start to any of the scene's targets.
  explicit Witness(const Problem& problem, WitnessOptions options = {});
  ~Witness();
  Witness(const Witness&) = delete;
  Witness& operator=(const Witness&) = delete;

  WitnessResult find(const Eigen::Vector3d& target) const;
  /// find() for each target, in parallel over options.threads; results in
  /// the targets' order, the same for any thread count.
  std::vector<WitnessResult> findAll(const std::vector<Eigen::Vector3d>& targets) const;

  std::size_t samples() const;
  double setupSeconds() const;  ///< wall time of the sampling (s)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Element `index` of the digit-scrambled Halton sequence in `dims`
/// dimensions (dims <= 32), each coordinate in [0, 1): the first dims primes
/// as bases, each digit of each dimension permuted by a permutation drawn
/// from `seed`. Deterministic across platforms.
Eigen::VectorXd scrambledHalton(std::uint64_t index, int dims, std::uint64_t seed);

}  // namespace cannula::evaluation
