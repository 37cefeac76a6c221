/// @file
/// The immutable description of a concentric tube robot: its tubes and the
/// base pose through which it is inserted (CONTRACT section 1).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <string>
#include <vector>

namespace cannula::kinematics {

/// One pre-curved tube. Lengths in scene units.
struct Tube {
  std::string name;
  /// Constant curvature k = 1/r (1/scene unit); 0 for a straight tube.
  double curvature = 0.0;
  /// Bounds on the length by which the tube extends beyond the previous one.
  double min_length = 0.0;
  double max_length = std::numeric_limits<double>::infinity();
  /// Outer diameter; 0 means the backbone alone (as in the paper).
  double outer_diameter = 0.0;

  /// Radius of curvature r = 1/k, +inf for a straight tube.
  double radiusOfCurvature() const {
    return curvature > 0.0 ? 1.0 / curvature : std::numeric_limits<double>::infinity();
  }
};

/// Base frame B, expressed in world W: `R_WB` columns are x_B, y_B, z_B.
struct BasePose {
  Eigen::Vector3d p_WB = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_WB = Eigen::Matrix3d::Identity();

  /// Builds the contract's base frame: z_B = direction (normalised), x_B =
  /// reference made orthogonal to z_B, y_B = z_B x x_B. Without a reference the
  /// world axis with the smallest |dot| with z_B is used (ties: x, y, z).
  /// Preconditions (checked by the scene loader): direction non-zero, reference
  /// not parallel to it.
  static BasePose fromDirection(const Eigen::Vector3d& position, const Eigen::Vector3d& direction,
                                const Eigen::Vector3d* reference = nullptr);
};

}  // namespace cannula::kinematics
