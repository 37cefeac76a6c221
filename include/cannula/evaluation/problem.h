/// @file
/// A scene made ready to plan: its kinematic model, loaded obstacles, required
/// clearance and planner options.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "cannula/core/disk_cache.h"
#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/obstacle_set.h"
#include "cannula/io/scene.h"
#include "cannula/kinematics/kinematic_model.h"
#include "cannula/planner/planner.h"

namespace cannula::evaluation {

using planner::Planner;
using planner::PlannerOptions;

/// How a scene is made into a Problem, beyond what the scene itself says.
struct ProblemOptions {
  /// Build (or read from the cache) the distance fields the optimizer's cost
  /// uses when the scene asks for them. Off for work that never plans
  /// (export, render): cost_obstacles are then the exact obstacles.
  bool distance_fields = true;
  /// The cache folder (distance fields and preprocessed meshes) used when
  /// the scene's planner.field_cache is empty; empty for none. The library
  /// reads no environment variable: the command line passes its default
  /// here (CANNULA_FIELD_CACHE, else the user's cache folder).
  std::string default_field_cache;
  /// false: no cache whatever the scene says (`--no-field-cache`).
  bool field_cache = true;
  /// Size bound of the cache folder, least recently used entries evicted
  /// beyond it (0: none).
  std::uint64_t field_cache_max_bytes = kDefaultCacheMaxBytes;
  /// Build (or read from the cache) the global stage's table of the robot
  /// when the method uses one. Off for work that never plans (export,
  /// render), where a cosserat robot's table would cost a shooting solve
  /// per sample.
  bool global_stage = true;
  /// Told, in a short phrase, what loading is doing as each slow step starts
  /// ("loading 3 obstacles", "distance field of skull (1 of 3 done)", "the global
  /// stage's table of 16384 configurations"): the command line's status
  /// line. Called from the loading threads, one call at a time; empty:
  /// nothing is told.
  std::function<void(const std::string&)> progress;
};

/// The problem options of a planning program (the command line, the Python
/// module): the field cache in $CANNULA_FIELD_CACHE ("off": none), else the
/// user's cache folder ($XDG_CACHE_HOME/cannula, else ~/.cache/cannula),
/// bounded by $CANNULA_CACHE_SIZE when set. The one place that reads those
/// variables. Throws InputError naming CANNULA_CACHE_SIZE when it is not a
/// size.
ProblemOptions environmentProblemOptions();

/// The cache a Problem of `scene` uses under `options`: disabled when the
/// options or the scene turn it off (or the method builds no fields), else
/// the scene's planner.field_cache folder, else options.default_field_cache.
DiskCache problemCache(const io::Scene& scene, const ProblemOptions& options);

/// The cache the global stage's table (planner::TipTable, kind "tips") is
/// read from and written to: the same folder and switches as problemCache,
/// for any scene whose planner has a global stage.
DiskCache tableCache(const io::Scene& scene, const ProblemOptions& options);

/// Owns what a Planner refers to. Not copyable or movable (the planner holds
/// references into it); hand it around by unique_ptr.
struct Problem {
  io::Scene scene;
  /// The scene's robot.model (io::robotModel), held here; `model` refers to it.
  std::unique_ptr<const kinematics::KinematicModel> model_storage;
  const kinematics::KinematicModel& model;
  /// The scene's obstacles, exact: validation and reported costs use these
  /// (meshes possibly read from the cache, bit for bit the same).
  geometry::ObstacleSet obstacles;
  /// One entry per distance field built or read from the cache (declared
  /// before cost_obstacles, which fills it).
  std::vector<geometry::DistanceFieldInfo> fields;
  /// What the optimizer's cost sees: `obstacles` with distance fields for
  /// the file-backed ones when the method is not "paper",
  /// planner.distance_fields is on and ProblemOptions::distance_fields is
  /// on (else the same obstacles).
  geometry::ObstacleSet cost_obstacles;
  Planner planner;

  explicit Problem(io::Scene scene, const ProblemOptions& options = {});

  /// A planner of this problem with other options (seed, time limit, ...):
  /// the same obstacles for validation and the same stand-ins for the cost
  /// as `planner`. It refers into the problem, which must outlive it.
  Planner plannerWith(PlannerOptions options) const {
    return Planner(model, obstacles, cost_obstacles, scene.clearance, std::move(options));
  }
  Problem(const Problem&) = delete;
  Problem& operator=(const Problem&) = delete;
};

/// Loads the scene at `path` and every obstacle it names. Throws
/// cannula::InputError on bad input.
std::unique_ptr<Problem> loadProblem(const std::string& path, const ProblemOptions& options = {});

}  // namespace cannula::evaluation
