/// @file
/// The global stage's table: configurations of one robot sampled once, with
/// their tips, indexed by tip position (a k-d tree), so a target's restarts
/// can start from configurations whose tips already lie near it.
///
/// The table belongs to a robot (tube set and model), not to a scene: tips
/// are stored in the robot's base frame B, so moving the base moves nothing
/// in it. Its key() fingerprints the model by content (every tube parameter,
/// and the tips of fixed probe configurations in B, so two models that move
/// differently never share a table) together with the sampling options and
/// the format version. Whoever caches tables (evaluation::Problem, in the
/// user's cache folder) stores serialize()'s bytes under key() and reads
/// them back with deserialize(), which refuses anything stale or corrupt.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cannula/kinematics/kinematic_model.h"

namespace cannula::planner {

struct TipTableOptions {
  /// Configurations sampled (0: no table).
  int samples = 16384;
  /// Seed of the sampling. Fixed by default (not the planner's seed), so
  /// every scene of a robot shares one table.
  std::uint64_t seed = 0x7469707461626c65ULL;
  /// Length range sampled for a straight tube without max_length (scene
  /// units; PlannerOptions::straight_initial_length by default).
  double straight_length = 10.0;
};

/// Immutable once built; queries are const and safe from several threads.
class TipTable {
 public:
  /// Samples options.samples configurations of `model`: tube i's length
  /// uniform in [min_length, max_length], but at most two full turns
  /// 4 pi r_i of a curved tube (r_i its radius of curvature); without a
  /// max_length up to one turn 2 pi r_i, or 2 straight_length for a straight
  /// tube. Its rotation uniform
  /// in [0, 2 pi); sample k draws from its own stream (seed, k), so the table
  /// does not depend on `threads`, which only share the tip evaluations.
  /// Samples whose tip is not finite (configurations the model cannot
  /// solve) are left out, and so are the elastically unstable ones of a
  /// model that reportsStability(), so size() may be less than
  /// options.samples.
  static TipTable build(const kinematics::KinematicModel& model, const TipTableOptions& options,
                        int threads = 1);

  /// The key a table of `model` built with `options` has.
  static std::uint64_t keyFor(const kinematics::KinematicModel& model,
                              const TipTableOptions& options);

  /// Binary form for a cache (format version, key, samples, doubles).
  std::string serialize() const;
  /// The table serialize() wrote, or nothing when `bytes` are not one with
  /// key `expected_key` (another version, another robot, truncated,
  /// corrupt, non-finite numbers): the caller rebuilds then.
  static std::optional<TipTable> deserialize(const std::string& bytes, std::uint64_t expected_key);

  std::uint64_t key() const;
  std::size_t size() const;
  std::size_t dof() const;
  /// Sample i's configuration and its tip in the base frame.
  kinematics::Configuration configuration(std::size_t i) const;
  Eigen::Vector3d tip_B(std::size_t i) const;

  /// The indices of the (up to) k samples whose tips lie nearest p_B (base
  /// frame), nearest first (ties by index), into `out`.
  void nearest(const Eigen::Vector3d& p_B, std::size_t k, std::vector<std::size_t>& out) const;

 private:
  struct Impl;
  explicit TipTable(std::shared_ptr<const Impl> impl);
  std::shared_ptr<const Impl> impl_;
};

}  // namespace cannula::planner
