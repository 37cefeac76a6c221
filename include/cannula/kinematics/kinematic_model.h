/// @file
/// The narrow interface the planner sees: configuration space bounds, a map
/// from a configuration to its backbone, and optional capabilities (closed-form
/// derivatives, reusable per-thread scratch memory) that the planner asks for
/// through virtual members, never by the model's type. A mechanics-based model
/// can be added beside CircularArcModel without touching the planner.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <optional>
#include <vector>

#include "cannula/kinematics/backbone.h"
#include "cannula/kinematics/jacobian.h"
#include "cannula/kinematics/tube_set.h"

namespace cannula::kinematics {

/// q = (l_1, theta_1, ..., l_N, theta_N): lengths in scene units, rotations in
/// radians about the base frame's z axis (absolute).
using Configuration = Eigen::VectorXd;

/// Where tube `tube`'s length and rotation sit in q (and in gradients,
/// Jacobian columns and bounds indexed like q).
inline Eigen::Index lengthIndex(std::size_t tube) { return static_cast<Eigen::Index>(2 * tube); }
inline Eigen::Index rotationIndex(std::size_t tube) {
  return static_cast<Eigen::Index>(2 * tube + 1);
}
inline double length(const Configuration& q, std::size_t tube) { return q[lengthIndex(tube)]; }
inline double rotation(const Configuration& q, std::size_t tube) { return q[rotationIndex(tube)]; }
inline double& length(Configuration& q, std::size_t tube) { return q[lengthIndex(tube)]; }
inline double& rotation(Configuration& q, std::size_t tube) { return q[rotationIndex(tube)]; }

/// Central differences of f(q) along every coordinate of q, with the steps
/// the library uses wherever a model has no closed form: lengths
/// 1e-4 * length_scale (scene units), rotations 1e-6 rad. Calls
/// column(i, (f(q + h e_i) - f(q - h e_i)) / (2 h)) for each i; `x` is
/// scratch (left equal to q), so a caller can reuse it without allocating.
/// The step of coordinate i in centralDifferences.
inline double differenceStep(Eigen::Index i, double length_scale) {
  return i % 2 == 0 ? 1e-4 * length_scale : 1e-6;
}

template <typename F, typename Column>
void centralDifferences(const Configuration& q, double length_scale, Configuration& x, F&& f,
                        Column&& column) {
  x = q;
  for (Eigen::Index i = 0; i < q.size(); ++i) {
    const double h = differenceStep(i, length_scale);
    x[i] = q[i] + h;
    const auto hi = f(x);
    x[i] = q[i] - h;
    const auto lo = f(x);
    x[i] = q[i];
    column(i, (hi - lo) / (2.0 * h));
  }
}

/// Throws std::invalid_argument "WHERE: a configuration of M values, expected
/// N (a length and a rotation per tube)" unless q holds 2 * tubes values:
/// the check every entry point taking a configuration makes (not an assert,
/// which a Release build drops).
void checkConfigurationSize(const Configuration& q, std::size_t tubes, const char* where);

/// Abstract kinematic model. Implementations are immutable; all methods are
/// const and safe to call from several threads at once (the overloads taking
/// a Workspace: each thread with its own workspace).
///
/// Required: tubeCount(), tube(), base(), backbone(q). Optional, with working
/// defaults:
/// - tip(q), when the tip is cheaper than the whole backbone;
/// - makeWorkspace() and backbone(q, workspace, out): scratch memory reused
///   from call to call, so repeated queries allocate nothing (the default
///   backbone(q, workspace, out) assigns backbone(q), which allocates);
/// - hasAnalyticJacobian(), derivatives() and tipAndJacobian(): closed-form
///   derivatives; without them callers take central differences.
class KinematicModel {
 public:
  /// Mutable scratch memory of one model for one thread at a time, made by
  /// that model's makeWorkspace() and passed back to the same model only.
  /// What it holds is the model's business; callers only keep it alive.
  class Workspace {
   public:
    virtual ~Workspace() = default;
  };

  virtual ~KinematicModel() = default;
  virtual std::size_t tubeCount() const = 0;
  std::size_t dof() const { return 2 * tubeCount(); }
  virtual const Tube& tube(std::size_t i) const = 0;
  virtual const BasePose& base() const = 0;
  /// The backbone of q (q.size() must be dof()).
  virtual Backbone backbone(const Configuration& q) const = 0;
  /// f(q), the tip position in world; may be cheaper than backbone(q).tip().
  virtual Eigen::Vector3d tip(const Configuration& q) const { return backbone(q).tip(); }

  /// A fresh workspace for this model (the default holds nothing).
  virtual std::unique_ptr<Workspace> makeWorkspace() const;

  /// Writes backbone(q) into `out`, reusing `out`'s storage and `workspace`
  /// (which must come from this model's makeWorkspace()). The result equals
  /// backbone(q) exactly. Models that override it allocate nothing once
  /// `out` and `workspace` have held a backbone of the same size.
  virtual void backbone(const Configuration& q, Workspace& workspace, Backbone& out) const;

  /// backbone(q, workspace, out) for a q near `reference`, the configuration
  /// of the last backbone(reference, workspace, ...) call (finite
  /// differences about reference). A model that solves for its backbone
  /// iteratively may start from reference's solution: the same solution
  /// branch in fewer iterations, equal to backbone(q) within the model's own
  /// tolerance rather than to the bit. The default (and any call whose
  /// reference is not the workspace's last configuration) is
  /// backbone(q, workspace, out).
  virtual void backboneNear(const Configuration& q, const Configuration& reference,
                            Workspace& workspace, Backbone& out) const;

  /// The capability query: true when derivatives() answers closed-form
  /// derivatives (and tipAndJacobian() uses them); false when callers must
  /// take finite differences of backbone() or tip().
  virtual bool hasAnalyticJacobian() const { return false; }

  /// Closed-form derivatives of the points of `backbone`, which must be this
  /// model's backbone(q), or nullptr when hasAnalyticJacobian() is false.
  /// The object lives in `workspace` (from this model's makeWorkspace()) and
  /// stays valid until the workspace's next use.
  virtual const BackboneDerivatives* derivatives(const Configuration& q, const Backbone& backbone,
                                                 Workspace& workspace) const;

  /// f(q) into `tip` and d f / d q (3 x dof()) into `J`. The default takes
  /// central differences of tip(q), with step 1e-4 * length_scale (scene
  /// units) for lengths and 1e-6 rad for rotations; a model with an analytic
  /// Jacobian overrides it with the closed form (and ignores length_scale).
  /// `workspace` must come from this model's makeWorkspace().
  virtual void tipAndJacobian(const Configuration& q, double length_scale, Workspace& workspace,
                              Eigen::Vector3d& tip, PointJacobian& J) const;

  /// d f / d q alone, as tipAndJacobian() gives it (with a fresh workspace).
  PointJacobian tipJacobian(const Configuration& q, double length_scale) const;

  /// The model's name, as a scene's robot.model spells it ("custom" for a
  /// model no scene can name).
  virtual const char* name() const { return "custom"; }

  /// The base translations beta_i of q (CONTRACT section 6), for models
  /// whose tubes have them; empty for the circular model.
  virtual std::vector<double> translations(const Configuration& q) const;

  /// The same model with its base at `base` (a free entry, CONTRACT section
  /// 7), or null when the model cannot be moved (the default). The three
  /// scene models override it.
  virtual std::unique_ptr<KinematicModel> withBase(const BasePose& base) const;

  /// Linear constraints on q beyond the box bounds of tube(i)'s lengths:
  /// feasible q have A q <= b, A = constraintMatrix() (dof() columns),
  /// b = constraintBound(). None (0 rows) by default.
  virtual const Eigen::MatrixXd& constraintMatrix() const;
  virtual const Eigen::VectorXd& constraintBound() const;
  /// Elastic stability of q for models that can snap (CONTRACT section 6):
  /// backbone(q).stable(), true or false; nullopt for models that cannot
  /// (circular, bending).
  std::optional<bool> stable(const Configuration& q) const { return backbone(q).stable(); }
  /// Whether backbone(q).stable() says true or false (a model that can
  /// snap) rather than nothing. False by default.
  virtual bool reportsStability() const { return false; }

  /// Moves q's lengths into the feasible set: the box of tube(i)'s
  /// [min_length, max_length] and the linear constraints. The default clamps
  /// into the box, which is the whole feasible set without constraints; a
  /// model with constraints overrides it. Rotations are left as they are.
  virtual void project(Configuration& q) const;
  /// The index of the first constraint row q violates by more than `slack`,
  /// or -1 when it meets them all.
  Eigen::Index violatedConstraint(const Configuration& q, double slack = 0.0) const;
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
  const char* name() const override { return "circular"; }
  std::unique_ptr<KinematicModel> withBase(const BasePose& base) const override;
  Backbone backbone(const Configuration& q) const override;

  /// Holds a BackboneJacobian and a backbone, reused from call to call.
  std::unique_ptr<Workspace> makeWorkspace() const override;
  /// Allocates nothing once `out` and `workspace` have held tubeCount() arcs.
  void backbone(const Configuration& q, Workspace& workspace, Backbone& out) const override;
  /// True: BackboneJacobian's closed form.
  bool hasAnalyticJacobian() const override { return true; }
  /// A BackboneJacobian of `backbone`, built in `workspace`.
  const BackboneDerivatives* derivatives(const Configuration& q, const Backbone& backbone,
                                         Workspace& workspace) const override;
  /// BackboneJacobian::tip() of backbone(q); length_scale is not used.
  void tipAndJacobian(const Configuration& q, double length_scale, Workspace& workspace,
                      Eigen::Vector3d& tip, PointJacobian& J) const override;

 private:
  std::vector<Tube> tubes_;
  BasePose base_;
};

}  // namespace cannula::kinematics
