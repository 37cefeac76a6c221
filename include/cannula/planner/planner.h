/// @file
/// Plans each tube's length and rotation so that the tip reaches a target and
/// the backbone keeps clear of every obstacle.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "cannula/geometry/obstacle_set.h"
#include "cannula/kinematics/kinematic_model.h"
#include "cannula/planner/cost.h"
#include "cannula/planner/options.h"
#include "cannula/planner/plan_result.h"
#include "cannula/planner/tip_table.h"

namespace cannula::planner {

/// Everything a plan depends on but the target. Holds references: the model
/// and obstacles must outlive the planner. plan() is const and thread safe, so
/// one Planner serves many targets from many threads.
class Planner {
 public:
  /// `clearance`: the scene's clearance beyond each tube's outer radius.
  /// Options are taken as given (scene units); see PlannerOptions::forUnits.
  Planner(const kinematics::KinematicModel& model, const geometry::ObstacleSet& obstacles,
          double clearance, PlannerOptions options);
  /// As above, with the obstacles the optimizer's cost sees in `cost_obstacles`
  /// (one per obstacle, in the same order: e.g. distance fields standing in
  /// for file-backed obstacles, see geometry::DistanceField). Validation and
  /// the reported cost always use `obstacles`, exactly; the "paper" method
  /// ignores `cost_obstacles`. Throws std::invalid_argument when the two
  /// sets differ in size.
  Planner(const kinematics::KinematicModel& model, const geometry::ObstacleSet& obstacles,
          const geometry::ObstacleSet& cost_obstacles, double clearance, PlannerOptions options);

  /// Plans for `target_W`. Never throws for numerical reasons: failing to
  /// find a valid plan is a status with a reason.
  PlanResult plan(const Eigen::Vector3d& target_W) const;

  const PlannerOptions& options() const { return options_; }
  /// The global stage's table (options().global_samples sampled
  /// configurations of the model), or null when the method has no global
  /// stage.
  const std::shared_ptr<const TipTable>& tipTable() const { return tip_table_; }

  /// The configurations the global stage starts `target_W`'s first
  /// restarts from, in restart order (see PlannerOptions::global_starts);
  /// empty without a global stage.
  std::vector<Eigen::VectorXd> globalStarts(const Eigen::Vector3d& target_W) const;

 private:
  // The far-field approximation the optimizer's cost uses (none for "paper").
  FarFieldApproximation farField() const;
  // globalStarts ranking the candidates by `cost` (the optimizer's); the
  // table indices of the candidates it does not keep go to `rest` (when
  // given), nearest first.
  std::vector<Eigen::VectorXd> globalStarts(const Eigen::Vector3d& target_W,
                                            const CostFunction& cost,
                                            std::vector<std::size_t>* rest = nullptr) const;

  const kinematics::KinematicModel& model_;
  const geometry::ObstacleSet& obstacles_;
  const geometry::ObstacleSet& cost_obstacles_;
  double clearance_;
  PlannerOptions options_;
  std::shared_ptr<const TipTable> tip_table_;
};

/// Whether `options` run a global stage: the "sqp" method with
/// global_samples and global_starts above 0.
bool usesGlobalStage(const PlannerOptions& options);

/// The table options the planner builds its TipTable with.
TipTableOptions tipTableOptions(const PlannerOptions& options);

/// The restart's initial configuration: l_i uniform in [0, r_i] clamped to
/// the tube's bounds (straight tubes: [0, min(max_length,
/// straight_initial_length)]), theta_i uniform in [0, 2pi). Restart k of a
/// seed is the same whatever the target.
Eigen::VectorXd initialConfiguration(const kinematics::KinematicModel& model,
                                     const PlannerOptions& options, int restart);

}  // namespace cannula::planner
