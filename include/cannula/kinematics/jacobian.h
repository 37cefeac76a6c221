/// @file
/// Closed-form derivatives of backbone points with respect to the
/// configuration q = (l_1, theta_1, ..., l_N, theta_N) of the contract's
/// circular-arc model (CONTRACT section 1).
///
/// Derivation, in world coordinates. Let S_i be arc i's start frame (origin
/// o_i, axes x_i, y_i, z_i; z_i is the tangent at the start) and E_i its end
/// frame (origin e_i = o_(i+1), tangent t_i). A point P distal of a joint
/// moves as a rigid body attached past that joint:
/// - theta_i enters through Rz(theta_i - theta_(i-1)) at S_i and
///   Rz(theta_(i+1) - theta_i) at S_(i+1), so for P on arc m >= i
///   dP/dtheta_i = z_i x (P - o_i) - [m > i] z_(i+1) x (P - o_(i+1));
/// - lengthening arc j < m moves E_j along t_j and turns it about y_j at
///   rate k_j: dP/dl_j = t_j + k_j y_j x (P - e_j);
/// - a point at arc length t = fraction * l_m along arc m (fraction held
///   fixed) moves along its own tangent: dP/dl_m = fraction * tangent(t).
/// Points of arc m do not depend on l_j, theta_j for j > m.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "cannula/kinematics/backbone.h"

namespace cannula::kinematics {

/// 3 x 2N Jacobian; column 2i is d/dl_i (dimensionless), column 2i+1 is
/// d/dtheta_i (scene units per radian).
using PointJacobian = Eigen::Matrix<double, 3, Eigen::Dynamic>;

/// One sample of a scalar function along a backbone arc, for
/// BackboneDerivatives::addSampleGradients: the point at arc length
/// fraction * (the arc's length) from the arc's start (fraction held fixed as
/// q changes), its position and unit tangent there, and the function's
/// gradient at that point. Vectors in world; p_W in scene units.
struct ArcSample {
  double fraction = 0.0;
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d tangent_W = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d g_W = Eigen::Vector3d::Zero();
};

/// Closed-form derivatives, with respect to q, of the points of one backbone
/// (one configuration of one model): what a KinematicModel with an analytic
/// Jacobian hands the planner (KinematicModel::derivatives). Arcs are indexed
/// as in Backbone::arcs(); a model's arcs need not be one per tube. Queries
/// are const and thread safe.
class BackboneDerivatives {
 public:
  virtual ~BackboneDerivatives() = default;

  /// The configuration's size: the number of columns of every Jacobian.
  virtual std::size_t dof() const = 0;

  /// d f / d q: the tip's Jacobian.
  virtual PointJacobian tip() const = 0;

  /// d P / d q for the point P at arc length fraction * l_arc along arc
  /// `arc` (fraction in [0, 1], held fixed, so P moves with l_arc).
  virtual PointJacobian point(std::size_t arc, double fraction) const = 0;

  /// out += scale * d l_arc / d q, l_arc the length of arc `arc` (scene
  /// units). `out` must hold dof() values.
  virtual void addLengthGradient(std::size_t arc, double scale,
                                 Eigen::Ref<Eigen::VectorXd> out) const = 0;

  /// out += sum_k g_k^T (d P_k / d q) over `count` samples of arc `arc`
  /// (each P_k at its fixed fraction of the arc's length): the chain rule for
  /// a sum of scalar functions of the points, with gradients g_k. The
  /// samples' p_W and tangent_W must be the backbone's own. `out` must hold
  /// dof() values.
  virtual void addSampleGradients(std::size_t arc, const ArcSample* samples, std::size_t count,
                                  Eigen::Ref<Eigen::VectorXd> out) const = 0;
};

/// Derivatives of points of one backbone, which must come from
/// CircularArcModel::backbone (its arcs chain as the contract's product of
/// Rz and A factors, with absolute rotations, and arc i's length is l_i).
/// Precomputes the frames once; every query is const, O(N), and thread safe.
/// Holds a copy of what it needs, not a reference to the backbone.
class BackboneJacobian final : public BackboneDerivatives {
 public:
  /// Empty (dof() == 0) until assign().
  BackboneJacobian() = default;
  explicit BackboneJacobian(const Backbone& backbone);

  /// Rebuilds for `backbone` in place, as BackboneJacobian(backbone) would;
  /// allocates nothing when it has held as many arcs before.
  void assign(const Backbone& backbone);

  std::size_t dof() const override { return 2 * arcs_.size(); }

  /// d f / d q: the tip's Jacobian.
  PointJacobian tip() const override;
  /// The same into `J` (resized to 3 x dof(); no allocation when it has that size).
  void tip(PointJacobian& J) const;

  /// d P / d q for the point P at arc length fraction * l_arc along arc `arc`
  /// (fraction in [0, 1], held fixed, so P moves with l_arc). The cost's
  /// sample points are of this kind (fraction j / n for sample j of n).
  PointJacobian point(std::size_t arc, double fraction) const override;

  /// out[2 arc] += scale: arc i's length is l_i.
  void addLengthGradient(std::size_t arc, double scale,
                         Eigen::Ref<Eigen::VectorXd> out) const override;

  /// By one addWrench over the samples (force = sum g_k, moment = sum p_k x
  /// g_k) plus the samples' motion along the arc, sum fraction_k g_k .
  /// tangent_k, in column 2 arc: O(N + count).
  void addSampleGradients(std::size_t arc, const ArcSample* samples, std::size_t count,
                          Eigen::Ref<Eigen::VectorXd> out) const override;

  /// out += g^T (d P / d q) for the same point, without forming the matrix:
  /// the chain rule for a scalar function of P with gradient g (world frame).
  /// `out` must hold dof() values.
  void addGradient(std::size_t arc, double fraction, const Eigen::Vector3d& g,
                   Eigen::Ref<Eigen::VectorXd> out) const;

  /// The part of addGradient that does not depend on where the points lie
  /// along arc `arc`, summed over a set of points of that arc: given
  /// force = sum_k g_k and moment = sum_k P_k x g_k (about the world origin),
  /// adds sum_k g_k^T (d P_k / d q) to `out` for every column but d/dl_arc
  /// (the points' own motion along the arc, which the caller adds as
  /// sum_k fraction_k g_k . tangent_k). O(N) per arc instead of per point.
  void addWrench(std::size_t arc, const Eigen::Vector3d& force, const Eigen::Vector3d& moment,
                 Eigen::Ref<Eigen::VectorXd> out) const;

  /// d h(q, s) / d q for the contract's h(q, s), the point at arc length
  /// s * (l_1 + ... + l_N) with s in [0, 1] held fixed (so the point slides
  /// along the backbone as any length changes). Where h(q, s) is an arc end
  /// the proximal arc is used (the derivative is one-sided there).
  PointJacobian pointAt(double s) const;

 private:
  struct ArcFrames {
    Arc arc;
    Eigen::Vector3d e;  // end point
    Eigen::Vector3d t;  // tangent at the end
  };
  // Columns of d P / d q for P on arc m, except the d/dl_m column, which the
  // callers add (it depends on how the point moves along its own arc).
  void proximalColumns(std::size_t m, const Eigen::Vector3d& P, PointJacobian& J) const;

  std::vector<ArcFrames> arcs_;
  Eigen::Vector3d tip_ = Eigen::Vector3d::Zero();
};

}  // namespace cannula::kinematics
