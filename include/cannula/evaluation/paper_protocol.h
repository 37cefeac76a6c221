/// @file
/// The seed paper's experimental protocol as a scene generator
/// (`cannula generate paper`): environments of 6 random spheres in a 20 cm
/// cube, a 3-tube cannula (r = 10, 5, 2 cm) and random targets drawn in a box
/// and rejected inside obstacles. The choices the paper leaves open are fixed
/// here (in cm) and documented in docs/batch.md.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace cannula::evaluation {

struct PaperProtocolOptions {
  std::uint64_t seed = 1;  ///< draws everything; also written as planner.seed
  int environments = 5;    ///< named paper-a, paper-b, ... (at most 26)
  int targets = 100;       ///< per environment
  /// Spheres per environment. Other than the paper's 6 (scaling studies),
  /// radii are the paper's scaled by (spheres / 6)^(-1/3), so the expected
  /// occupied volume stays that of 6 paper spheres; with 6 the draws are
  /// exactly the protocol's.
  int spheres = 6;
  /// robot.model of the scenes: "circular" (the paper's tubes) or
  /// "bending" (the physical variant: the same spheres and targets with
  /// kPaperNitinolSet, whose exposed lengths have the paper's range).
  std::string model = "circular";
};

/// One tube of the physical variant's nitinol set (cm; docs/models.md).
struct NitinolTube {
  double length, curved_length, outer_diameter, inner_diameter;
};
/// Outer to inner: superelastic nitinol tubing sizes 2.39/2.01, 1.60/1.27
/// and 0.86/0.58 mm, the paper's radii 10, 5, 2 cm.
inline constexpr NitinolTube kPaperNitinolSet[3] = {
    {20.0, 20.0, 0.239, 0.201}, {40.0, 20.0, 0.160, 0.127}, {60.0, 20.0, 0.086, 0.058}};
/// Pa (nitinol datasheets: 40-75 GPa); only ratios between tubes matter.
inline constexpr double kNitinolYoungsModulus = 60e9;

/// One generated environment. Everything in cm, world frame.
struct PaperEnvironment {
  std::string name;  ///< "paper-a", ...
  std::vector<Eigen::Vector3d> centers;
  std::vector<double> radii;
  Eigen::Vector3d box_min, box_max;  ///< the target box
  std::vector<Eigen::Vector3d> targets;
  int rejected = 0;  ///< target samples dropped because inside a sphere
};

// The protocol's fixed choices (cm).
constexpr double kPaperCube = 20.0;  ///< workspace [0, 20]^3
constexpr int kPaperSpheres = 6;
constexpr double kPaperRadiusMin = 1.0;  ///< sphere radii uniform in [1, 2.5]
constexpr double kPaperRadiusMax = 2.5;
constexpr double kPaperStartKeepOut = 2.0;  ///< sphere surfaces at least this far from the start
constexpr double kPaperBoxSide = 5.0;       ///< target box edge
constexpr double kPaperMaxLength = 20.0;    ///< every tube's max_length

/// Draws the environments. Environment e uses its own random stream (seed,
/// e), and its targets are drawn last, so a run with fewer targets or
/// environments yields a prefix of a larger one. Portable: the same on every
/// platform and standard library. Coordinates are rounded to 1e-4 cm before
/// targets are tested against the spheres.
std::vector<PaperEnvironment> paperEnvironments(const PaperProtocolOptions& options);

/// The scene file (CONTRACT section 3, units cm) of one environment.
std::string paperSceneJson(const PaperEnvironment& environment,
                           const PaperProtocolOptions& options);

/// Writes each scene as DIR/<name>.json and DIR/manifest.txt (atomically;
/// creates DIR). Returns the paths written. Throws InputError on bad options
/// or an unwritable folder.
std::vector<std::string> writePaperProtocol(const PaperProtocolOptions& options,
                                            const std::string& dir);

}  // namespace cannula::evaluation
