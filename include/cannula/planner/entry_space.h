/// @file
/// A free entry (CONTRACT section 7): where the planner may put the robot's
/// base and which way it may point it, and how restarts spread over that.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cannula/kinematics/kinematic_model.h"
#include "cannula/kinematics/tube_set.h"

namespace cannula::planner {

/// Where the entry point may lie (world, scene units).
struct EntryRegion {
  enum class Kind { kSphere, kDisc, kPoints, kMesh };
  Kind kind = Kind::kSphere;
  /// kSphere (the ball |p - center| <= radius) and kDisc (the disc of
  /// `radius` about `center` in the plane through it normal to `normal`).
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit (kDisc)
  double radius = 0.0;
  /// kPoints: the candidate entries; kMesh: the patch's vertices.
  std::vector<Eigen::Vector3d> points;
  /// kMesh: the patch's triangles (indices into `points`); any point of them.
  std::vector<std::array<int, 3>> triangles;

  /// Distance from p to the region (0 inside it).
  double distance(const Eigen::Vector3d& p) const;
};

/// The entry pose an attempt uses: position (world) and unit direction.
struct EntryPose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
};

/// The set of entry poses a scene allows: a region for the position (none:
/// the nominal position only) and a cone of half-angle `cone` about the
/// nominal direction (0: that direction only). Immutable and thread safe.
///
/// Parameterisation: each attempt's pose is chosen when its restart begins
/// (restart 0: the nominal pose) and held while the tube variables are
/// optimised; restarts spread over the pose space (see pose()).
class EntrySpace {
 public:
  /// `nominal`: start.position and start.direction (normalised here);
  /// `reference`: start.reference, if given; `cone` in radians, in [0, pi).
  EntrySpace(const EntryPose& nominal, std::optional<Eigen::Vector3d> reference,
             std::optional<EntryRegion> region, double cone);

  /// Whether the pose is left to the planner (a region or a cone > 0).
  bool free() const { return region_.has_value() || cone_ > 0.0; }
  const EntryPose& nominal() const { return nominal_; }
  const std::optional<EntryRegion>& region() const { return region_; }
  /// start.reference, if the scene gives one.
  const std::optional<Eigen::Vector3d>& reference() const { return reference_; }
  double cone() const { return cone_; }  ///< radians

  /// Restart `restart`'s pose under `seed`: restart 0 the nominal pose; the
  /// others spread over the region (a sphere or disc: a scrambled Halton
  /// sequence mapped to equal-area (disc) or equal-volume (ball) strata;
  /// points and mesh patches: farthest-point order from the nominal entry,
  /// on a mesh each triangle's point chosen by seeded barycentric
  /// coordinates) and directions over the cone (uniform in solid angle, by
  /// the same sequence's next two coordinates). A function of (seed,
  /// restart) alone: the same for any thread count.
  EntryPose pose(std::uint64_t seed, int restart) const;

  /// Local moves of a pose, for the search that moves the entry with the
  /// tube variables: moveCount() coordinates (the region's: 3 for a ball, 2
  /// in a disc's plane, 3 for a mesh patch, none for points; then 2 tilts
  /// when the cone is open). moved() steps coordinate k by `step` (scene
  /// units for positions, radians for tilts) and projects the result back
  /// (project()).
  int moveCount() const;
  EntryPose moved(const EntryPose& pose, int k, double step) const;
  /// The initial step of coordinate k: a quarter of the region's radius (a
  /// patch: of its bounding box's half diagonal), a quarter of the cone.
  double initialStep(int k) const;
  /// The pose of the space nearest `pose`: the position's closest point of
  /// the region (points: the nearest listed one), the direction turned
  /// towards start.direction until it lies within the cone.
  EntryPose project(const EntryPose& pose) const;

  /// The contract's base frame for `pose` (CONTRACT section 1 with the
  /// scene's reference, or the default axis rule, for this direction).
  kinematics::BasePose base(const EntryPose& pose) const;

  /// Whether `pose` lies in the region (within positionTolerance()) and its
  /// direction in the cone (within kAngleTolerance); `why` says which fails.
  bool contains(const EntryPose& pose, std::string* why = nullptr) const;
  /// 1e-9 times (1 + the region's extent): rounding of the maps above.
  double positionTolerance() const { return position_tolerance_; }
  static constexpr double kAngleTolerance = 1e-9;  ///< radians

 private:
  EntryPose nominal_;
  std::optional<Eigen::Vector3d> reference_;
  std::optional<EntryRegion> region_;
  double cone_ = 0.0;
  double position_tolerance_ = 1e-9;
  Eigen::Vector3d axis_x_, axis_y_;  // completing nominal_.direction to a frame
  std::vector<std::size_t> order_;   // points / triangles in farthest-point order
  double patch_size_ = 0.0;          // a mesh patch's bounding box half diagonal
};

struct PlanResult;

/// The model a plan was made with: `model` based at the plan's start pose
/// (PlanResult::start_position and start_direction, framed by
/// entry->base()), or null when the plan has none or `entry` is null (the
/// plan then used `model` itself). Throws std::invalid_argument when the
/// model cannot be moved (KinematicModel::withBase answers null).
std::unique_ptr<kinematics::KinematicModel> modelAtPlanEntry(
    const kinematics::KinematicModel& model, const EntrySpace* entry, const PlanResult& plan);

}  // namespace cannula::planner
