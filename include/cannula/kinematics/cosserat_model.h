/// @file
/// The torsionally compliant "cosserat" model (CONTRACT section 6; Rucker
/// and Webster 2010, Dupont et al. 2010), without external load.
///
/// Each tube j twists along its length: psi_j(s) is the angle of its
/// material frame in the backbone's torsion-free frame (psi_j = alpha_j in
/// the bending model). Bending is as in BendingModel with psi_j(s) in place
/// of alpha_j:
///   u(s) = sum_j E_j I_j k_j(s) (-sin psi_j, cos psi_j) / sum_j E_j I_j.
/// The twist minimises the elastic energy; its Euler-Lagrange equations are
///   psi_j' = w_j,   G_j J_j w_j' = E_j I_j k_j(s) (cos psi_j u_x + sin psi_j u_y)
/// over the tubes present at s. Behind the entry the tubes are held straight,
/// so there w_j is constant and psi_j(0) = alpha_j - beta_j w_j(0). At each
/// tip the torque vanishes: w_j(s_j) = 0. The unknown initial twist rates
/// w_j(0) are found by shooting: Newton's method on the tip residuals, with
/// the Jacobian from the variational equations integrated alongside, and an
/// adaptive Dormand-Prince 5(4) integrator between breakpoints.
///
/// Backbone. The curve is smooth, not a chain of arcs. cannula represents it
/// by arcs of at most `max_step` arc length, each with the curvature at its
/// midpoint (psi there by cubic Hermite interpolation of psi and w), and
/// sets Backbone::uncertainty to an estimate of how far the true curve may
/// lie from those arcs. The estimate is the largest gap between two
/// second-order chains (midpoint curvature and the mean of the end
/// curvatures), doubled, plus the integrator's tolerance times the length.
/// Validation adds it to every clearance it requires. It is an estimate,
/// not a proof: tests check it against a chain 16 times finer.
///
/// The shooting starts from w(0) = 0; when Newton's method fails from there,
/// it follows the solution from the bending model (torsional compliance 0)
/// to the tubes' own compliance in steps. A configuration it cannot solve
/// within 80 integrations of at most 20000 steps each has no backbone: its tip and points are NaN,
/// which no validation accepts and every solver treats as a failed evaluation.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "cannula/kinematics/bending_model.h"
#include "cannula/kinematics/kinematic_model.h"

namespace cannula::kinematics {

struct CosseratOptions {
  /// Error per step of the adaptive integrator: on psi in radians
  /// (absolute), on w times the cannula's length (relative to its size).
  double tolerance = 1e-6;
  /// The backbone's arcs are at most this long (scene units; and at most
  /// about a million arcs in all); 0: an eighth of the smallest
  /// precurvature radius (a tenth of the longest tube for straight tubes).
  double max_step = 0.0;
  /// Newton iterations of the shooting at most.
  int max_iterations = 40;
  /// Converged when every tip's |w_j(s_j)| times the cannula's length is
  /// below this (radians).
  double residual_tolerance = 1e-10;
};

/// The twist along the cannula for one configuration.
struct TwistSolution {
  bool converged = false;
  int iterations = 0;
  /// max_j |w_j(s_j)| * s_N at the end (radians).
  double residual = 0.0;
  /// w_j(0), the unknowns of the shooting.
  Eigen::VectorXd initial_rate;
  /// Nodes from the entry to the distal tip: arc length, psi and w there.
  std::vector<double> s;
  std::vector<Eigen::VectorXd> psi, w;
  /// Elastic stability (Gilbert, Hendrick and Webster 2015; Dupont et al.
  /// 2010): the determinant of d w(s) / d w(0), the tubes' rows frozen at
  /// their tips, stays positive from the entry to the distal tip. For two
  /// tubes that end together this is the classic test: no conjugate point,
  /// L sqrt((1 + nu) k_1 k_2) < pi / 2 without transmission lengths.
  bool stable = false;
  /// That determinant's smallest value over the nodes.
  double min_determinant = 0.0;
};

class CosseratModel final : public KinematicModel {
 public:
  /// Throws std::invalid_argument as PhysicalTubeSet does, or for options
  /// that are not positive finite numbers.
  CosseratModel(std::vector<PhysicalTube> tubes, BasePose base, CosseratOptions options = {});

  std::size_t tubeCount() const override { return tubes_.size(); }
  const Tube& tube(std::size_t i) const override { return tubes_.view(i); }
  const PhysicalTubeSet& tubes() const { return tubes_; }
  const BasePose& base() const override { return base_; }
  const char* name() const override { return "cosserat"; }
  bool reportsStability() const override { return true; }
  std::unique_ptr<KinematicModel> withBase(const BasePose& base) const override;
  const CosseratOptions& options() const { return options_; }

  Backbone backbone(const Configuration& q) const override;
  Eigen::Vector3d tip(const Configuration& q) const override { return backbone(q).tip(); }

  /// Keeps the last configuration solved through it and its initial twist
  /// rates, for backboneNear().
  std::unique_ptr<Workspace> makeWorkspace() const override;
  /// backbone(q), remembering q's solution in `workspace`.
  void backbone(const Configuration& q, Workspace& workspace, Backbone& out) const override;
  /// The shooting starts from the rates of the workspace's last solution
  /// (when that was `reference`'s) instead of 0; when Newton's method fails
  /// from there, the solve is backbone(q)'s. The workspace keeps
  /// reference's solution.
  void backboneNear(const Configuration& q, const Configuration& reference, Workspace& workspace,
                    Backbone& out) const override;

  std::vector<double> translations(const Configuration& q) const override {
    return tubes_.translations(q);
  }
  const Eigen::MatrixXd& constraintMatrix() const override { return tubes_.constraintMatrix(); }
  const Eigen::VectorXd& constraintBound() const override { return tubes_.constraintBound(); }
  void project(Configuration& q) const override { tubes_.project(q); }

  /// The twist of q: the shooting's outcome and the nodes of the final
  /// integration (at most max_step apart).
  TwistSolution twist(const Configuration& q) const;
  /// The same, Newton's method starting from the initial rates `start`
  /// (N values); when it fails from there, twist(q).
  TwistSolution twist(const Configuration& q, const Eigen::VectorXd& start) const;
  /// The backbone of a solved twist (NaN when it did not converge), with
  /// Backbone::stable() = TwistSolution::stable.
  Backbone backboneOf(const Configuration& q, const TwistSolution& twist) const;

 private:
  PhysicalTubeSet tubes_;
  BasePose base_;
  CosseratOptions options_;
  double max_step_ = 0.0;
  TwistSolution solveTwist(const Configuration& q, const Eigen::VectorXd* start) const;
};

}  // namespace cannula::kinematics
