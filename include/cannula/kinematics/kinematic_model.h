/// @file
/// The narrow interface the planner sees: configuration space bounds and a map
/// from a configuration to its backbone. A mechanics-based model can be added
/// beside CircularArcModel without touching the planner.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "cannula/kinematics/backbone.h"
#include "cannula/kinematics/tube_set.h"

namespace cannula::kinematics {

/// q = (l_1, theta_1, ..., l_N, theta_N): lengths in scene units, rotations in
/// radians about the base frame's z axis (absolute).
using Configuration = Eigen::VectorXd;

inline double length(const Configuration& q, std::size_t tube) { return q[2 * tube]; }
inline double rotation(const Configuration& q, std::size_t tube) { return q[2 * tube + 1]; }

/// Abstract kinematic model. Implementations are immutable; all methods are
/// const and safe to call from several threads at once.
class KinematicModel {
 public:
  virtual ~KinematicModel() = default;
  virtual std::size_t tubeCount() const = 0;
  std::size_t dof() const { return 2 * tubeCount(); }
  virtual const Tube& tube(std::size_t i) const = 0;
  virtual const BasePose& base() const = 0;
  /// The backbone of q (q.size() must be dof()).
  virtual Backbone backbone(const Configuration& q) const = 0;
  /// f(q), the tip position in world; may be cheaper than backbone(q).tip().
  virtual Eigen::Vector3d tip(const Configuration& q) const { return backbone(q).tip(); }
};

/// The contract's simplified model: outer tubes dominate, tubes are
/// torsionally rigid, tube i follows its own circular arc.
/// T = B * Rz(theta_1) A(k_1,l_1) * Rz(theta_2-theta_1) A(k_2,l_2) * ...
class CircularArcModel final : public KinematicModel {
 public:
  CircularArcModel(std::vector<Tube> tubes, BasePose base);

  std::size_t tubeCount() const override { return tubes_.size(); }
  const Tube& tube(std::size_t i) const override { return tubes_[i]; }
  const std::vector<Tube>& tubes() const { return tubes_; }
  const BasePose& base() const override { return base_; }
  Backbone backbone(const Configuration& q) const override;

 private:
  std::vector<Tube> tubes_;
  BasePose base_;
};

}  // namespace cannula::kinematics
