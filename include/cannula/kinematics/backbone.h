/// @file
/// The backbone curve of a configuration: a chain of circular arcs, one per
/// tube, each bending toward its start frame's local +x.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <optional>
#include <vector>

namespace cannula::kinematics {

/// One circular arc (or straight segment when curvature is 0). Its start frame
/// S is given in world W; the arc bends toward +x_S, starts tangent to +z_S.
struct Arc {
  Eigen::Matrix3d R_WS = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p_WS = Eigen::Vector3d::Zero();
  double curvature = 0.0;  ///< 1/scene unit, >= 0
  double length = 0.0;     ///< scene units, >= 0
  /// The tube whose outer wall this arc is (the outermost tube along it),
  /// numbered like KinematicModel::tube(): its diameter and clearance apply.
  std::size_t tube = 0;

  /// Point at arc length t in [0, length] from the arc's start, in world.
  Eigen::Vector3d point(double t) const;
  /// Frame at arc length t: R_WS * Ry(curvature * t). Column 2 is the tangent.
  Eigen::Matrix3d frame(double t) const;
};

/// Points and tangents at t = 0, h, 2 h, ... along one arc, by a rotation
/// recurrence: one sine and cosine per arc instead of two per point. Each
/// step adds about one rounding error, so after n steps a point is off by a
/// few n ulp of the arc's radius (1e-14 relative at a hundred steps).
/// Straight arcs step exactly.
class ArcSteps {
 public:
  /// Keeps its own copy of `arc`.
  ArcSteps(const Arc& arc, double h);
  /// The point and tangent (unit) at the current step, in world.
  Eigen::Vector3d point() const;
  Eigen::Vector3d tangent() const;
  /// Moves to the next step.
  void next();

 private:
  Arc arc_;
  double t_ = 0.0, h_;
  // Rotation by one step, and the current angle's sin and 1 - cos (kept
  // instead of cos: no cancellation near the start of the arc).
  double step_sin_ = 0.0, step_vers_ = 0.0;
  double sin_ = 0.0, vers_ = 0.0;
};

/// A point sampled along the backbone, with the arc it lies on and the share
/// of the backbone's length it stands for (trapezoidal weights, summing to the
/// total length; all 1 when the backbone has zero length).
struct BackbonePoint {
  Eigen::Vector3d p_W;
  std::size_t arc = 0;
  double weight = 0.0;
};

/// The backbone h(q, s): arcs in order from the base (tube 1) to the tip (tube N).
class Backbone {
 public:
  Backbone() = default;
  Backbone(std::vector<Arc> arcs, const Eigen::Matrix3d& R_W_tip, const Eigen::Vector3d& p_W_tip);

  const std::vector<Arc>& arcs() const { return arcs_; }
  double totalLength() const { return total_length_; }
  /// f(q): the tip position, world frame.
  const Eigen::Vector3d& tip() const { return p_W_tip_; }
  const Eigen::Matrix3d& tipFrame() const { return R_W_tip_; }
  /// How far the model's true curve may lie from these arcs (scene units):
  /// 0 for models whose backbone is exactly arcs; a smooth curve represented
  /// by arcs (the cosserat model) sets its estimate, which validation adds
  /// to every clearance it requires.
  double uncertainty() const { return uncertainty_; }
  void setUncertainty(double u) { uncertainty_ = u; }
  /// Elastic stability of the configuration that made it, for models whose
  /// tubes can snap (the cosserat model); nullopt for models that cannot.
  const std::optional<bool>& stable() const { return stable_; }
  void setStable(std::optional<bool> stable) { stable_ = stable; }

  /// h(q, s) for s in [0, 1] (clamped): the point at arc length s * totalLength().
  Eigen::Vector3d pointAt(double s) const;

  /// Points at most `spacing` apart along every arc, every arc end included
  /// (each arc of length L is cut into ceil(L / spacing) equal pieces, at
  /// most 1e6, one when L is infinite; shared ends appear once; zero-length
  /// arcs add nothing). Always holds the start.
  std::vector<BackbonePoint> sample(double spacing) const;
  /// The same points into `out` (replacing its contents, reusing its
  /// capacity: no allocation when it has held as many points before).
  void sample(double spacing, std::vector<BackbonePoint>& out) const;

  /// The number of equal pieces sample() cuts an arc of length L into:
  /// ceil(L / spacing), at least 1 and at most 1e6 (1 when not finite).
  static std::size_t samplePieces(double length, double spacing);

  /// Rebuilding in place, for models that fill a backbone without allocating
  /// (KinematicModel::backbone(q, workspace, out)): clear(), appendArc() for
  /// each arc from the base, then setTip() gives what Backbone(arcs, R_W_tip,
  /// p_W_tip) gives, keeping the arc storage's capacity.
  void clear();
  /// Room for `count` arcs without reallocating.
  void reserve(std::size_t count) { arcs_.reserve(count); }
  void appendArc(const Arc& arc);
  void setTip(const Eigen::Matrix3d& R_W_tip, const Eigen::Vector3d& p_W_tip);

 private:
  std::vector<Arc> arcs_;
  double total_length_ = 0.0;
  Eigen::Matrix3d R_W_tip_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p_W_tip_ = Eigen::Vector3d::Zero();
  double uncertainty_ = 0.0;
  std::optional<bool> stable_;
};

}  // namespace cannula::kinematics
