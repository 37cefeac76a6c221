/// @file
/// The obstacle cost c(q) = sum over obstacles of the integral of 1/d^2 along
/// the backbone (CONTRACT section 2), with a finite barrier near and inside
/// obstacles.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <limits>
#include <memory>
#include <vector>

#include "cannula/geometry/obstacle_set.h"
#include "cannula/kinematics/jacobian.h"
#include "cannula/kinematics/kinematic_model.h"

namespace cannula::planner {

/// 1/d^2 for d >= eps; below eps its tangent line, 1/eps^2 + 2 (eps - d)/eps^3:
/// finite, continuous with a continuous slope, and still growing with
/// penetration, so a point on or inside an obstacle never yields inf or NaN.
double barrierPotential(double d, double eps);

/// d barrierPotential / dd: -2/d^3 for d >= eps, -2/eps^3 below.
double barrierDerivative(double d, double eps);

namespace detail {
class FarField;
class ExactTerms;
struct PointPotential;
}  // namespace detail

/// The optimiser's far-field approximation of the cost, Barnes-Hut style
/// (off by default: the cost is then exact). A bounding-volume hierarchy
/// over the obstacles' bounds() is built once per CostFunction, each node
/// with a second-order expansion of its obstacles' terms about the mean of
/// their box centres, each obstacle standing as |p - c_j| - rho_j with rho_j
/// fitted to probes far away (exact for spheres; for other shapes the probes'
/// misfit counts in the node's spread). At each sample point p a node whose
/// box B is farther than the barrier distance and whose obstacles' spread is
/// at most `opening` times dist(p, B) is not opened: it adds its expansion,
/// clamped to [N / maxdist(p, B)^2, N / dist(p, B)^2]; the other nodes are
/// opened down to leaves of at most 4 obstacles, queried exactly.
///
/// The bound: every obstacle in B is at a distance in [dist(p, B),
/// maxdist(p, B)], so its exact term lies in that range too, and the
/// approximate sum at p differs from the exact one by at most the sum over
/// the far nodes of N (1 / dist(p, B)^2 - 1 / maxdist(p, B)^2); the cost,
/// a weighted mean over the samples, by at most the same mean of it. That is
/// the worst case; the expansion's error is third order in spread / distance.
/// Measured on 600 random spheres of the scaling scenes with opening 1, the
/// error at a point is 0.5 % on average and at most 3 % (tests/planner/
/// test_cost_far_field.cpp). The gradient is the exact gradient of the
/// approximation, which jumps by at most the bound where a node's criterion
/// flips.
struct FarFieldApproximation {
  /// Opening criterion (a node's spread over its box's distance); 0: exact.
  double opening = 0.0;
  /// With fewer obstacles the cost stays exact (nothing is built).
  std::size_t min_obstacles = 64;
};

/// Evaluates c(q). Immutable and thread safe; holds references to the model
/// and obstacles, which must outlive it.
class CostFunction {
 public:
  /// Scratch memory for one thread's evaluations of one CostFunction (made by
  /// its makeWorkspace()): the model's workspace, a backbone and the sample
  /// buffers, reused from call to call. With a model that fills backbones in
  /// place (KinematicModel::backbone(q, workspace, out)) and obstacles whose
  /// queries allocate nothing, an evaluation with a warm workspace and a
  /// gradient vector of size dof() allocates nothing. Movable, not copyable.
  class Workspace {
   public:
    Workspace(Workspace&&) noexcept;
    Workspace& operator=(Workspace&&) noexcept;
    ~Workspace();

    /// The backbone of the configuration of the last cost(q, workspace),
    /// costAtMost() or evaluate() through this workspace, and the model's
    /// derivatives of it (so a caller that needs the tip or its Jacobian at
    /// the same q need not compute the backbone again). derivatives() is
    /// null unless that call was an evaluate() with a gradient that used
    /// closed-form derivatives.
    const kinematics::Backbone& backbone() const { return backbone_; }
    const kinematics::BackboneDerivatives* derivatives() const { return derivatives_; }
    /// d f / d q at that configuration when the last call was an evaluate()
    /// with a gradient by finite differences (a model without closed-form
    /// derivatives): the forward differences of the tips of the very
    /// backbones the gradient took, with kinematics::differenceStep's steps
    /// and spacing() as the length scale. Null otherwise
    /// (derivatives()->tip() is the closed form).
    const kinematics::PointJacobian* differencedTipJacobian() const {
      return tip_jacobian_valid_ ? &tip_jacobian_ : nullptr;
    }

   private:
    friend class CostFunction;
    Workspace() = default;
    const kinematics::KinematicModel* model_ = nullptr;  // whose workspace model_workspace_ is
    std::unique_ptr<kinematics::KinematicModel::Workspace> model_workspace_;
    kinematics::Backbone backbone_;
    kinematics::Backbone centre_;  // q's backbone while numericGradient differences about q
    const kinematics::BackboneDerivatives* derivatives_ = nullptr;  // of backbone_, or null
    std::vector<kinematics::BackbonePoint> points_;
    std::vector<kinematics::ArcSample> samples_;
    std::vector<Eigen::Vector3d> arc_points_;         // one arc's sample points
    std::vector<detail::PointPotential> potentials_;  // and the sum's terms there
    std::vector<double> values_;                      // the sum at cost()'s points
    Eigen::VectorXd x_;
    kinematics::PointJacobian tip_jacobian_;
    bool tip_jacobian_valid_ = false;
  };

  /// `spacing`: largest distance between sample points (scene units);
  /// `barrier_distance`: eps of barrierPotential (scene units).
  CostFunction(const kinematics::KinematicModel& model, const geometry::ObstacleSet& obstacles,
               double spacing, double barrier_distance);
  /// The same, approximated as `far_field` says (see FarFieldApproximation):
  /// then cost() and evaluate() answer c~, not c.
  CostFunction(const kinematics::KinematicModel& model, const geometry::ObstacleSet& obstacles,
               double spacing, double barrier_distance, const FarFieldApproximation& far_field);

  /// Sum over obstacles of the mean of barrierPotential(d) over the backbone
  /// points, each weighted by the share of arc length it stands for (the
  /// trapezoidal rule, so the cost does not jump as sample counts change).
  double cost(const kinematics::Backbone& backbone) const;
  double cost(const kinematics::Configuration& q) const { return cost(model_.backbone(q)); }
  /// The same, with `workspace`'s buffers (it must come from this cost's
  /// makeWorkspace()); equal to the overloads without one.
  double cost(const kinematics::Backbone& backbone, Workspace& workspace) const;
  double cost(const kinematics::Configuration& q, Workspace& workspace) const;
  /// cost(q, workspace) when it is at most `bound` (the same number, to the
  /// bit), else +infinity, found without summing the rest of the backbone
  /// once the part summed exceeds it (every term is non-negative).
  double costAtMost(const kinematics::Configuration& q, double bound, Workspace& workspace) const;

  /// A fresh workspace for this cost function and its model.
  Workspace makeWorkspace() const;

  /// c(q), and its gradient with respect to q in `gradient` when not null
  /// (resized to dof()). The value equals cost(q) up to rounding.
  ///
  /// The gradient is that of the cost at fixed sample counts: each arc's
  /// count n_i = ceil(l_i / spacing) is piecewise constant in l_i, and where
  /// it jumps the trapezoidal cost is continuous but its slope is not; the
  /// gradient is the one of the piece that holds q. It includes the motion
  /// of each sample (sample j of arc i sits at arc length j l_i / n_i, so it
  /// moves with l_i), the derivative of the weights (l_i / n_i shares) and
  /// of the normalisation by the total length. An arc of zero length counts
  /// as one piece, giving the one-sided derivative at l_i = 0; when every
  /// length is zero the gradient is zero.
  ///
  /// Distance gradients come from each obstacle's Obstacle::distance(); an
  /// obstacle that answers a zero gradient is differentiated by central
  /// differences of signedDistance() with step 1e-3 * spacing. The motion
  /// of the samples comes from the model's closed-form derivatives
  /// (KinematicModel::derivatives); with a model that has none
  /// (hasAnalyticJacobian() false) the whole gradient is taken by forward
  /// differences of cost(q), step 1e-4 * spacing in lengths and 1e-6 rad in
  /// rotations, each point's backbone by KinematicModel::backboneNear about q.
  double evaluate(const kinematics::Configuration& q, Eigen::VectorXd* gradient) const;
  /// The same with `workspace` (from this cost's makeWorkspace(); one per
  /// thread): see Workspace for when it allocates nothing. Equal results.
  double evaluate(const kinematics::Configuration& q, Eigen::VectorXd* gradient,
                  Workspace& workspace) const;

  const kinematics::KinematicModel& model() const { return model_; }
  const geometry::ObstacleSet& obstacles() const { return obstacles_; }
  double spacing() const { return spacing_; }
  /// Whether cost() and evaluate() answer the far-field approximation c~
  /// (a FarFieldApproximation was given, on, with enough obstacles).
  bool approximates() const { return far_field_ != nullptr; }

 private:
  /// Throws std::invalid_argument unless `workspace` was made by this cost's
  /// makeWorkspace() (its model's workspace is of that model's type).
  void checkWorkspace(const Workspace& workspace) const;
  // cost(q, workspace) and costAtMost(q, bound, workspace); `caller` names
  // the function in a configuration-size error.
  // `near`: the backbone by KinematicModel::backboneNear about it.
  double costOf(const kinematics::Configuration& q, double bound, Workspace& workspace,
                const char* caller, const kinematics::Configuration* near = nullptr) const;
  /// The cost of sample points; `workspace`, when not null, lends its
  /// buffers; bound: see costAtMost (infinity: the whole sum).
  double costOfPoints(const std::vector<kinematics::BackbonePoint>& points, Workspace* workspace,
                      double bound = std::numeric_limits<double>::infinity()) const;
  double numericGradient(const kinematics::Configuration& q, Eigen::VectorXd& gradient,
                         Workspace& workspace) const;

  const kinematics::KinematicModel& model_;
  const geometry::ObstacleSet& obstacles_;
  double spacing_;
  double barrier_distance_;
  std::shared_ptr<const detail::FarField> far_field_;  // null: exact
  std::shared_ptr<const detail::ExactTerms> exact_;    // the exact terms, spheres inline
};

}  // namespace cannula::planner
