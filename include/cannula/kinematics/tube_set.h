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

/// One tube of a mechanics-based model (CONTRACT section 6): a straight
/// proximal part and a precurved distal part of constant curvature, with its
/// cross-section and material. Lengths in scene units, moduli in Pa (only
/// their ratios between tubes matter to the backbone's shape).
struct PhysicalTube {
  std::string name;
  /// Total length, base to tip.
  double length = 0.0;
  /// The precurved distal part's length (at most `length`).
  double curved_length = 0.0;
  /// Curvature 1/r of the precurved part (1/scene unit); 0 for straight.
  double curvature = 0.0;
  double outer_diameter = 0.0;
  double inner_diameter = 0.0;
  double youngs_modulus = 0.0;
  double shear_modulus = 0.0;
  /// Bounds on the base translation beta (scene units, beta <= 0 always).
  double translation_min = -std::numeric_limits<double>::infinity();
  double translation_max = 0.0;

  /// The annulus' second moment of area, pi (OD^4 - ID^4) / 64.
  double secondMomentOfArea() const;
  /// Its polar moment, 2 I.
  double polarMomentOfArea() const { return 2.0 * secondMomentOfArea(); }
  /// E I: the bending stiffness.
  double bendingStiffness() const { return youngs_modulus * secondMomentOfArea(); }
  /// G J: the torsional stiffness.
  double torsionalStiffness() const { return shear_modulus * polarMomentOfArea(); }
};

/// The default shear modulus of the contract, E / (2 (1 + 0.3)).
inline double defaultShearModulus(double youngs_modulus) { return youngs_modulus / 2.6; }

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
