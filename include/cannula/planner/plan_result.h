/// @file
/// The outcome of planning for one target (CONTRACT section 4). Plain data.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "cannula/planner/options.h"

namespace cannula::planner {

enum class PlanStatus { kSuccess, kFailed };

/// What one restart ended with (the paper lets the user choose among them).
struct RestartOutcome {
  Eigen::VectorXd q;
  bool valid = false;
  /// Whether validity was checked. The paper method checks every restart;
  /// the others only those whose cost beat the best valid plan so far
  /// (valid is then false and min_clearance NaN for the rest).
  bool checked = false;
  /// The cost the optimizer minimised (on distance fields where it used them).
  double cost = 0.0;
  double tip_error = 0.0;
  /// For a checked restart: to validation_tolerance (paper method), or the
  /// smallest value the validity check met (others; an upper bound, +inf
  /// when every distance it asked was cut short above its bound).
  double min_clearance = 0.0;
};

struct PlanResult {
  /// kSuccess only for a plan valid per CONTRACT section 2, certified along
  /// the whole backbone (see validation.h).
  PlanStatus status = PlanStatus::kFailed;
  /// Why the plan failed; empty on success.
  std::string reason;
  /// The plan, or the best attempt on failure; empty (size 0) when none was made.
  Eigen::VectorXd q;
  /// The base translation beta_i of each tube, for models that have them
  /// (KinematicModel::translations; CONTRACT section 6); empty otherwise.
  std::vector<double> translations;
  /// Elastic stability for models that can snap (CONTRACT section 6);
  /// nullopt otherwise.
  std::optional<bool> stable;
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  Eigen::Vector3d tip = Eigen::Vector3d::Zero();
  double tip_error = std::numeric_limits<double>::quiet_NaN();
  double cost = std::numeric_limits<double>::quiet_NaN();
  /// Smallest signed distance from the backbone to any obstacle minus the
  /// required clearance (> 0 for a valid plan); +inf without obstacles.
  double min_clearance = std::numeric_limits<double>::quiet_NaN();
  /// Obstacle closest to violating, by name (empty without obstacles).
  std::string closest_obstacle;
  double time_s = 0.0;
  /// The entry pose the plan uses (world, scene units; direction unit) when
  /// the scene leaves it free (CONTRACT section 7); nullopt for a fixed entry.
  std::optional<Eigen::Vector3d> start_position;
  std::optional<Eigen::Vector3d> start_direction;

  // Diagnostics.
  /// The method that planned it (none for a plan read without one).
  std::optional<Method> method;
  /// The robot model that planned it (KinematicModel::name(): "circular",
  /// "bending", "cosserat"); empty for a plan read without one.
  std::string model;
  int restarts = 0;          ///< restarts run
  int checked_restarts = 0;  ///< restarts whose validity was checked (see RestartOutcome)
  int valid_restarts = 0;    ///< checked restarts that ended in a valid plan
  long evaluations = 0;      ///< objective evaluations, all restarts
  /// The time limit stopped the restarts (the plan may still be a success:
  /// a valid plan found in time counts).
  bool timed_out = false;
  std::vector<RestartOutcome> outcomes;  ///< one per restart, in order

  bool success() const { return status == PlanStatus::kSuccess; }
  bool hasAttempt() const { return q.size() > 0; }
};

}  // namespace cannula::planner
