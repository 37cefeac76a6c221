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

/// Derivatives of points of one backbone, which must come from
/// CircularArcModel::backbone (its arcs chain as the contract's product of
/// Rz and A factors, with absolute rotations). Precomputes the frames once;
/// every query is const, O(N), and thread safe. Holds a copy of what it needs,
/// not a reference to the backbone.
class BackboneJacobian {
 public:
  explicit BackboneJacobian(const Backbone& backbone);

  std::size_t dof() const { return 2 * arcs_.size(); }

  /// d f / d q: the tip's Jacobian.
  PointJacobian tip() const;

  /// d P / d q for the point P at arc length fraction * l_arc along arc `arc`
  /// (fraction in [0, 1], held fixed, so P moves with l_arc). The cost's
  /// sample points are of this kind (fraction j / n for sample j of n).
  PointJacobian point(std::size_t arc, double fraction) const;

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
  Eigen::Vector3d tip_;
};

}  // namespace cannula::kinematics
