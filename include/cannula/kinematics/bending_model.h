/// @file
/// Mechanics-based tube models (CONTRACT section 6) sharing one
/// configuration convention, and the torsionally rigid "bending" model.
///
/// Configuration. A physical model takes the same q = (l_1, theta_1, ...,
/// l_N, theta_N) as CircularArcModel, with l_i the length by which tube i
/// reaches beyond tube i-1's tip (the plan's `length`, CONTRACT section 4)
/// and theta_i = alpha_i, tube i's base rotation. The contract's base
/// translations follow linearly: tube i's tip sits at arc length
/// s_i = l_1 + ... + l_i and its base at beta_i = s_i - length_i, so
/// d/d beta_i = d/d l_i - d/d l_(i+1) (the last tube: d/d l_N). In these
/// coordinates the contract's feasibility rules are box bounds,
/// 0 <= l_1 <= length_1 and 0 <= l_i <= length_i - length_(i-1) (inner
/// tubes at least as long as outer ones), which tube(i) reports as
/// min_length / max_length; the translation bounds of tube 1 tighten its
/// box, those of tubes 2..N are linear constraints on the running sums
/// (KinematicModel::linearConstraints).
///
/// Bending model. Torsionally rigid tubes, each with a straight proximal part
/// and a precurved distal part of curvature k_i and length curved_length_i.
/// Where a set of tubes overlaps, the backbone's curvature vector, in the
/// torsion-free frame that starts as the base frame B, is
///   u = sum_j E_j I_j Rz(alpha_j) (0, k_j(s), 0) / sum_j E_j I_j
/// over the tubes present at s (those with s < s_j), k_j(s) = k_j on the
/// precurved part (s > s_j - curved_length_j) and 0 elsewhere. u is constant
/// between the breakpoints (tips and precurvature starts), so the backbone
/// is a chain of circular arcs: each bends toward Rz(phi) x of the frame, with
/// phi = atan2(-u_x, u_y), curvature |u|. Only s in [0, s_N] is in the body.
///
/// Derivatives are closed-form (BendingJacobian): a change du of an arc's
/// curvature vector rotates every point P distal of arc length t along it by
/// the world rotation R(t) du about the backbone point p(t), so
/// dP = integral over the arc of R(t) du x (P - p(t)) dt, whose integrals of
/// sines and cosines are written out in bending_model.cpp; a change of an
/// arc's length moves distal points as in the circular model.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "cannula/kinematics/jacobian.h"
#include "cannula/kinematics/kinematic_model.h"
#include "cannula/kinematics/tube_set.h"

namespace cannula::kinematics {

/// The tubes of a mechanics-based model and what every such model derives
/// from them alike: the planner's view of each tube (box bounds on l_i in
/// q), the translation constraints, and the map between q and the base
/// values (beta_i, alpha_i).
class PhysicalTubeSet {
 public:
  /// Throws std::invalid_argument naming the tube when its numbers cannot
  /// describe a tube (non-finite, negative or zero where a size must be
  /// positive, inner diameter not below the outer, curved part longer than
  /// the tube), when an inner tube is shorter than the one around it, or
  /// when the translation bounds leave no feasible configuration.
  explicit PhysicalTubeSet(std::vector<PhysicalTube> tubes);

  std::size_t size() const { return tubes_.size(); }
  const PhysicalTube& physical(std::size_t i) const { return tubes_[i]; }
  const std::vector<PhysicalTube>& physical() const { return tubes_; }
  /// The planner's view of tube i: name, precurvature, outer diameter, and
  /// the box bounds of l_i.
  const Tube& view(std::size_t i) const { return views_[i]; }

  /// beta_i = s_i - length_i for each tube.
  std::vector<double> translations(const Configuration& q) const;
  /// q of the base values (beta_i, alpha_i): l_i = s_i - s_(i-1), theta_i = alpha_i.
  Configuration fromBaseValues(const std::vector<double>& beta,
                               const std::vector<double>& alpha) const;
  /// Moves q's lengths into the feasible set (box and translation bounds)
  /// tube by tube: each running sum s_i is clamped into the range that
  /// keeps every later tube feasible, so the result is feasible and equals
  /// q where q already was.
  void project(Configuration& q) const;
  /// Rows A q <= b for the translation bounds of tubes 2..N (tube 1's are
  /// in its box bounds); none when those are unbounded.
  const Eigen::MatrixXd& constraintMatrix() const { return A_; }
  const Eigen::VectorXd& constraintBound() const { return b_; }

 private:
  std::vector<PhysicalTube> tubes_;
  std::vector<Tube> views_;
  Eigen::MatrixXd A_;
  Eigen::VectorXd b_;
  // The range of each running sum s_i that some feasible q reaches.
  std::vector<double> sum_lo_, sum_hi_;
};

/// Closed-form derivatives of the points of a BendingModel backbone (see the
/// file comment). Built by BendingModel::derivatives; every query is const,
/// O(arcs x dof) at most, and thread safe.
class BendingJacobian final : public BackboneDerivatives {
 public:
  std::size_t dof() const override { return static_cast<std::size_t>(dL_.cols()); }
  PointJacobian tip() const override;
  void tip(PointJacobian& J) const;
  PointJacobian point(std::size_t arc, double fraction) const override;
  void addLengthGradient(std::size_t arc, double scale,
                         Eigen::Ref<Eigen::VectorXd> out) const override;
  void addSampleGradients(std::size_t arc, const ArcSample* samples, std::size_t count,
                          Eigen::Ref<Eigen::VectorXd> out) const override;

 private:
  friend class BendingModel;
  struct ArcData {
    Arc arc;
    Eigen::Vector3d e;  // end point
    Eigen::Vector3d t;  // tangent at the end
  };
  // dP/dq += (the motion of P, distal of arc k's end, under arc k's changes).
  void addProximal(std::size_t k, const Eigen::Vector3d& P, PointJacobian& J) const;
  // The same for P at arc length T along arc k itself, but for d/dL_k.
  void addWithin(std::size_t k, const Eigen::Vector3d& P, double T, PointJacobian& J) const;

  std::vector<ArcData> arcs_;
  // Per arc (rows), d/dq (columns) of its length and of its curvature
  // vector's components along the arc's start frame x and y axes.
  Eigen::MatrixXd dL_, dux_, duy_;
  Eigen::Vector3d tip_ = Eigen::Vector3d::Zero();
};

/// The torsionally rigid "bending" model (CONTRACT section 6).
class BendingModel final : public KinematicModel {
 public:
  /// Throws std::invalid_argument as PhysicalTubeSet does.
  BendingModel(std::vector<PhysicalTube> tubes, BasePose base);

  std::size_t tubeCount() const override { return tubes_.size(); }
  const Tube& tube(std::size_t i) const override { return tubes_.view(i); }
  const PhysicalTubeSet& tubes() const { return tubes_; }
  const BasePose& base() const override { return base_; }
  const char* name() const override { return "bending"; }
  std::unique_ptr<KinematicModel> withBase(const BasePose& base) const override;
  Backbone backbone(const Configuration& q) const override;

  std::unique_ptr<Workspace> makeWorkspace() const override;
  /// Allocates nothing once `out` and `workspace` have held as many arcs.
  void backbone(const Configuration& q, Workspace& workspace, Backbone& out) const override;
  bool hasAnalyticJacobian() const override { return true; }
  const BackboneDerivatives* derivatives(const Configuration& q, const Backbone& backbone,
                                         Workspace& workspace) const override;
  void tipAndJacobian(const Configuration& q, double length_scale, Workspace& workspace,
                      Eigen::Vector3d& tip, PointJacobian& J) const override;

  std::vector<double> translations(const Configuration& q) const override {
    return tubes_.translations(q);
  }
  const Eigen::MatrixXd& constraintMatrix() const override { return tubes_.constraintMatrix(); }
  const Eigen::VectorXd& constraintBound() const override { return tubes_.constraintBound(); }
  void project(Configuration& q) const override { tubes_.project(q); }

  /// One piece of the backbone between breakpoints (public for tests and
  /// for models built on this one).
  struct Segment {
    double start = 0.0, end = 0.0;  ///< arc length from the entry
    /// The tube whose s_j (tip or precurvature start) each end is, -1 for
    /// the entry (s = 0): d end / d l_i = [i <= end_tube].
    int start_tube = -1, end_tube = -1;
    std::size_t outer = 0;                        ///< outermost tube present
    Eigen::Vector2d u = Eigen::Vector2d::Zero();  ///< curvature vector, frame coordinates
    double stiffness = 0.0;                       ///< sum of E I of the tubes present
  };
  /// The segments of q in order from the entry; one of zero length when the
  /// whole cannula is behind the entry. `out` is reused.
  void segments(const Configuration& q, std::vector<Segment>& out) const;

 private:
  PhysicalTubeSet tubes_;
  BasePose base_;
};

}  // namespace cannula::kinematics
