#include "cannula/io/scene.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <limits>
#include <sstream>

#include "cannula/core/error.h"
#include "cannula/core/math.h"
#include "cannula/core/units.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/io/plan_io.h"
#include "cannula/kinematics/bending_model.h"
#include "cannula/kinematics/cosserat_model.h"
#include "cannula/planner/entry_space.h"
#include "json_reader.h"

namespace cannula::io {

namespace {

using detail::describe;
using detail::Json;
using detail::JsonReader;

// Magnitudes (see kMaxSceneMagnitude and kMinSceneLength): a number past
// them is bad input, named by its key, before anything computes with it.
std::string magnitudeLimits() {
  return "every coordinate and length must be within 1e9 scene units (and a positive length at "
         "least 1e-9)";
}

// A number of the scene with magnitude at most kMaxSceneMagnitude.
double bounded(const JsonReader& r, const Json& j, double v, const std::string& where) {
  if (!(std::abs(v) <= kMaxSceneMagnitude))
    r.fail(where, describe(j) + " is too large: " + magnitudeLimits());
  return v;
}

// A length >= 0 (0 allowed).
double length(const JsonReader& r, const Json& j, const std::string& where) {
  return bounded(r, j, r.nonNegative(j, where), where);
}

// A length > 0 that something divides by or counts steps of.
double positiveLength(const JsonReader& r, const Json& j, const std::string& where) {
  const double v = bounded(r, j, r.positive(j, where), where);
  if (v < kMinSceneLength) r.fail(where, describe(j) + " is too small: " + magnitudeLimits());
  return v;
}

Eigen::Vector3d point(const JsonReader& r, const Json& j, const std::string& where) {
  const Eigen::Vector3d v = r.vec3(j, where);
  for (std::size_t i = 0; i < 3; ++i)
    bounded(r, j[i], v[static_cast<Eigen::Index>(i)], JsonReader::element(where, i));
  return v;
}

std::string unitsOf(const JsonReader& r, const Json& j, const std::string& where, double& in_cm) {
  const std::string units = r.string(j, where);
  const auto cm = unitInCentimetres(units);
  if (!cm) r.fail(where, "unknown units \"" + units + "\" (expected \"mm\", \"cm\" or \"m\")");
  in_cm = *cm;
  return units;
}

kinematics::Tube parseTube(const JsonReader& r, const Json& j, const std::string& where,
                           std::size_t index) {
  r.object(j, where);
  r.warnUnknown(j, where,
                {"name", "radius_of_curvature", "min_length", "max_length", "outer_diameter"});
  kinematics::Tube tube;
  tube.name = "tube " + std::to_string(index + 1);
  if (const Json* v = r.find(j, "name")) tube.name = r.string(*v, JsonReader::child(where, "name"));
  if (const Json* v = r.find(j, "radius_of_curvature")) {
    const std::string key = JsonReader::child(where, "radius_of_curvature");
    const double radius = length(r, *v, key);
    if (radius > 0.0 && radius < kMinSceneLength)
      r.fail(key, describe(*v) + " is too small: " + magnitudeLimits());
    // 0, like null or absence, means straight (as the contract's reference checker reads it).
    tube.curvature = radius > 0.0 ? 1.0 / radius : 0.0;
  }
  if (const Json* v = r.find(j, "min_length"))
    tube.min_length = length(r, *v, JsonReader::child(where, "min_length"));
  if (const Json* v = r.find(j, "max_length")) {
    const std::string key = JsonReader::child(where, "max_length");
    tube.max_length = length(r, *v, key);
    if (tube.max_length < tube.min_length)
      r.fail(key, "max_length " + describe(*v) + " is below min_length");
  }
  if (const Json* v = r.find(j, "outer_diameter"))
    tube.outer_diameter = length(r, *v, JsonReader::child(where, "outer_diameter"));
  return tube;
}

// A tube of a mechanics-based model (CONTRACT section 6).
kinematics::PhysicalTube parsePhysicalTube(const JsonReader& r, const Json& j,
                                           const std::string& where, std::size_t index) {
  r.object(j, where);
  r.warnUnknown(
      j, where,
      {"name", "length", "curved_length", "radius_of_curvature", "outer_diameter", "inner_diameter",
       "youngs_modulus", "shear_modulus", "translation_min", "translation_max"});
  const auto key = [&](const char* name) { return JsonReader::child(where, name); };
  kinematics::PhysicalTube t;
  t.name = "tube " + std::to_string(index + 1);
  if (const Json* v = r.find(j, "name")) t.name = r.string(*v, key("name"));
  t.length = positiveLength(r, r.require(j, "length", where), key("length"));
  t.curved_length = t.length;
  if (const Json* v = r.find(j, "curved_length")) {
    t.curved_length = length(r, *v, key("curved_length"));
    if (t.curved_length > t.length)
      r.fail(key("curved_length"), describe(*v) + " is longer than the tube's length");
  }
  if (const Json* v = r.find(j, "radius_of_curvature")) {
    const double radius = length(r, *v, key("radius_of_curvature"));
    if (radius > 0.0 && radius < kMinSceneLength)
      r.fail(key("radius_of_curvature"), describe(*v) + " is too small: " + magnitudeLimits());
    t.curvature = radius > 0.0 ? 1.0 / radius : 0.0;
  }
  t.outer_diameter =
      positiveLength(r, r.require(j, "outer_diameter", where), key("outer_diameter"));
  if (const Json* v = r.find(j, "inner_diameter")) {
    t.inner_diameter = length(r, *v, key("inner_diameter"));
    if (!(t.inner_diameter < t.outer_diameter))
      r.fail(key("inner_diameter"), describe(*v) + " is not below the outer_diameter");
  }
  // Moduli in Pa: positive and finite, within what a product E I keeps finite.
  const auto modulus = [&](const Json& v, const char* name) {
    const double m = r.positive(v, key(name));
    if (!(m <= 1e15)) r.fail(key(name), describe(v) + " is not a modulus in Pa (at most 1e15)");
    return m;
  };
  t.youngs_modulus = modulus(r.require(j, "youngs_modulus", where), "youngs_modulus");
  t.shear_modulus = kinematics::defaultShearModulus(t.youngs_modulus);
  if (const Json* v = r.find(j, "shear_modulus")) t.shear_modulus = modulus(*v, "shear_modulus");
  if (!(t.bendingStiffness() > 0.0))
    r.fail(key("outer_diameter"), "the tube's bending stiffness E I underflows to 0");
  if (const Json* v = r.find(j, "translation_min"))
    t.translation_min =
        bounded(r, *v, r.number(*v, key("translation_min")), key("translation_min"));
  if (const Json* v = r.find(j, "translation_max")) {
    t.translation_max =
        bounded(r, *v, r.number(*v, key("translation_max")), key("translation_max"));
    if (t.translation_max > 0.0)
      r.fail(key("translation_max"),
             describe(*v) + " is positive: a tube's base stays behind the entry (beta <= 0)");
  }
  if (t.translation_min > t.translation_max)
    r.fail(key("translation_min"), "translation_min is above translation_max");
  if (t.translation_max < -t.length)
    r.fail(key("translation_max"),
           "translation_max is below -length: the tube's tip could never reach the entry");
  return t;
}

Eigen::Matrix4d parseTransform(const JsonReader& r, const Json& j, const std::string& where) {
  Eigen::Matrix4d X;
  const bool nested =
      j.is_array() && j.size() == 4 &&
      std::all_of(j.begin(), j.end(), [](const Json& row) { return row.is_array(); });
  const bool flat = j.is_array() && j.size() == 16;
  if (!nested && !flat)
    r.fail(where,
           "expected a 4x4 row-major matrix (4 rows of 4, or 16 numbers), got " + describe(j));
  for (int row = 0; row < 4; ++row) {
    if (nested && j[row].size() != 4)
      r.fail(JsonReader::element(where, row),
             "expected a row of 4 numbers, got " + describe(j[row]));
    for (int col = 0; col < 4; ++col) {
      const Json& v = nested ? j[row][col] : j[row * 4 + col];
      const std::string at = nested ? JsonReader::element(JsonReader::element(where, row), col)
                                    : JsonReader::element(where, row * 4 + col);
      X(row, col) = bounded(r, v, r.number(v, at), at);
    }
  }
  if (X.row(3) != Eigen::RowVector4d(0, 0, 0, 1))
    r.fail(where, "the last row must be [0, 0, 0, 1] (an affine transform)");
  if (std::abs(X.topLeftCorner<3, 3>().determinant()) < 1e-12)
    r.fail(where, "the transform is singular");
  return X;
}

// The linear map from file to scene coordinates (transform times unit
// conversion) must scale by 1e-9 to 1e9 in every direction, and by no more
// than 1e9 times as much in one as in another: outside that its products or
// its inverse (octomaps map every query back) overflow, or lose every digit.
void checkScale(const JsonReader& r, const geometry::FileSource& file, const std::string& where) {
  const Eigen::Matrix3d A = file.transform.topLeftCorner<3, 3>() * file.scale;
  const Eigen::Vector3d singular = Eigen::JacobiSVD<Eigen::Matrix3d>(A).singularValues();
  const double largest = singular.maxCoeff(), smallest = singular.minCoeff();
  std::ostringstream what;
  what.precision(3);
  if (!(largest <= kMaxSceneMagnitude)) {
    what << "scales file coordinates by " << largest
         << " (with the unit conversion), more than 1e9";
  } else if (!(smallest >= kMinSceneLength)) {
    what << "scales file coordinates by " << smallest
         << " (with the unit conversion), less than 1e-9";
  } else if (largest > 1e9 * smallest) {
    what << "is too ill-conditioned: it scales by " << largest << " in one direction and by "
         << smallest << " in another (at most 1e9 times apart)";
  } else {
    return;
  }
  r.fail(where, "the transform " + what.str());
}

// A labelmap's `labels` (a non-empty array of 32-bit integers; absent:
// every non-zero label) and `space` ("LPS", the default, or "RAS").
void parseLabelmapKeys(const JsonReader& r, const Json& j, const std::string& where,
                       geometry::FileSource& file) {
  if (const Json* v = r.find(j, "labels")) {
    const std::string key = JsonReader::child(where, "labels");
    const Json& labels = r.array(*v, key);
    if (labels.empty())
      r.fail(key, "expected at least one label (omit the key for every non-zero label)");
    for (std::size_t i = 0; i < labels.size(); ++i)
      file.labels.push_back(static_cast<std::int32_t>(r.integer(
          labels[i], JsonReader::element(key, i), std::numeric_limits<std::int32_t>::min(),
          std::numeric_limits<std::int32_t>::max())));
  }
  if (const Json* v = r.find(j, "space")) {
    const std::string key = JsonReader::child(where, "space");
    const std::string space = r.string(*v, key);
    if (space != "LPS" && space != "RAS")
      r.fail(key, "unknown space \"" + space + "\" (expected \"LPS\" or \"RAS\")");
    file.ras = space == "RAS";
  }
}

geometry::ObstacleSpec parseObstacle(const JsonReader& r, const Json& j, const std::string& where,
                                     std::size_t index, double scene_unit_in_cm,
                                     const std::filesystem::path& folder) {
  r.object(j, where);
  geometry::ObstacleSpec spec;
  spec.scene_file = r.file();
  spec.key = where;
  const std::string type = r.string(r.require(j, "type", where), JsonReader::child(where, "type"));
  const std::optional<geometry::ObstacleKind> kind = geometry::parseObstacleKind(type);
  if (!kind)
    r.fail(JsonReader::child(where, "type"),
           "unknown obstacle type \"" + type +
               "\" (expected sphere, mesh, tetmesh, octomap, points or labelmap)");
  spec.kind = *kind;
  spec.name = type + " #" + std::to_string(index + 1);
  if (const Json* v = r.find(j, "name")) spec.name = r.string(*v, JsonReader::child(where, "name"));
  if (spec.kind == geometry::ObstacleKind::kSphere) {
    r.warnUnknown(j, where, {"type", "name", "center", "radius"});
    geometry::SphereSource sphere;
    sphere.center = point(r, r.require(j, "center", where), JsonReader::child(where, "center"));
    sphere.radius =
        positiveLength(r, r.require(j, "radius", where), JsonReader::child(where, "radius"));
    spec.source = sphere;
    return spec;
  }
  const bool mesh = spec.kind == geometry::ObstacleKind::kMesh;
  const bool points = spec.kind == geometry::ObstacleKind::kPoints;
  const bool labelmap = spec.kind == geometry::ObstacleKind::kLabelmap;
  if (mesh)
    r.warnUnknown(j, where,
                  {"type", "name", "file", "units", "transform", "surface", "free_inside", "cap"});
  else if (points)
    r.warnUnknown(j, where,
                  {"type", "name", "file", "units", "transform", "radius", "free_inside"});
  else if (labelmap)
    r.warnUnknown(j, where,
                  {"type", "name", "file", "units", "transform", "labels", "space", "free_inside"});
  else
    r.warnUnknown(j, where, {"type", "name", "file", "units", "transform", "free_inside"});
  geometry::FileSource file;
  const std::string file_key = JsonReader::child(where, "file");
  file.path_as_written = r.string(r.require(j, "file", where), file_key);
  if (file.path_as_written.empty()) r.fail(file_key, "empty path");
  const std::filesystem::path p(file.path_as_written);
  file.path = (p.is_absolute() ? p : folder / p).lexically_normal().string();
  double file_unit_in_cm = scene_unit_in_cm;
  if (const Json* v = r.find(j, "units"))
    unitsOf(r, *v, JsonReader::child(where, "units"), file_unit_in_cm);
  file.scale = file_unit_in_cm / scene_unit_in_cm;
  if (const Json* v = r.find(j, "transform")) {
    file.transform = parseTransform(r, *v, JsonReader::child(where, "transform"));
    checkScale(r, file, JsonReader::child(where, "transform"));
  }
  if (const Json* v = r.find(j, "surface"); v && mesh)
    file.surface = r.boolean(*v, JsonReader::child(where, "surface"));
  if (labelmap) parseLabelmapKeys(r, j, where, file);
  if (points)
    file.radius =
        positiveLength(r, r.require(j, "radius", where), JsonReader::child(where, "radius"));
  if (const Json* v = r.find(j, "free_inside"))
    file.free_inside = r.boolean(*v, JsonReader::child(where, "free_inside"));
  if (const Json* v = r.find(j, "cap"); v && mesh) {
    file.cap = r.boolean(*v, JsonReader::child(where, "cap"));
    if (file.cap && !file.free_inside)
      r.fail(JsonReader::child(where, "cap"),
             "\"cap\" closes a lumen's open ends and needs \"free_inside\": true");
  }
  if (file.free_inside && file.surface)
    r.fail(JsonReader::child(where, "free_inside"),
           "a \"surface\" mesh has no inside to be free (drop one of the two keys)");
  spec.source = file;
  return spec;
}

// The keys of a scene's `planner` block (plannerKeys()).
const std::initializer_list<const char*> kPlannerKeys = {
    "method",
    "tolerance",
    "spacing",
    "time_limit",
    "restarts",
    "max_restarts",
    "seed",
    "straight_initial_length",
    "mu0",
    "beta",
    "mu_max_factor",
    "max_penalty_iterations",
    "initial_step",
    "armijo_sigma",
    "max_iterations",
    "function_tolerance",
    "gradient_step",
    "gradient_step_rotation",
    "barrier_distance",
    "validation_tolerance",
    "tip_fraction",
    "cost_settle",
    "sqp_evaluations",
    "patience",
    "global_samples",
    "global_candidates",
    "global_starts",
    "far_field_opening",
    "far_field_min_obstacles",
    "threads",
    "distance_fields",
    "allow_unstable",
    "field_cell",
    "field_margin",
    "field_max_nodes",
    "field_cache",
};

void parsePlanner(const JsonReader& r, const Json& j, planner::PlannerOptions& o) {
  const std::string where = "planner";
  r.object(j, where);
  r.warnUnknown(j, where, kPlannerKeys);
  auto key = [&](const char* k) { return JsonReader::child(where, k); };
  auto positive = [&](const char* k, double& out) {
    if (const Json* v = r.find(j, k)) out = r.positive(*v, key(k));
  };
  // Lengths (and the steps of the search): within kMinSceneLength and kMaxSceneMagnitude.
  auto positiveLen = [&](const char* k, double& out) {
    if (const Json* v = r.find(j, k)) out = positiveLength(r, *v, key(k));
  };
  auto count = [&](const char* k, int& out, long long min) {
    if (const Json* v = r.find(j, k)) out = static_cast<int>(r.integer(*v, key(k), min, 1000000));
  };
  if (const Json* v = r.find(j, "method")) {
    const std::string name = r.string(*v, key("method"));
    const std::optional<planner::Method> method = planner::parseMethod(name);
    if (!method) r.fail(key("method"), planner::unknownMethodMessage(name));
    o.method = *method;
  }
  positiveLen("tolerance", o.tolerance);
  positiveLen("spacing", o.spacing);
  if (const Json* v = r.find(j, "time_limit")) o.time_limit = r.nonNegative(*v, key("time_limit"));
  count("restarts", o.restarts, 1);
  count("max_restarts", o.max_restarts, 0);
  if (const Json* v = r.find(j, "seed"))
    o.seed = static_cast<std::uint64_t>(
        r.integer(*v, key("seed"), 0, std::numeric_limits<long long>::max()));
  positiveLen("straight_initial_length", o.straight_initial_length);
  positive("mu0", o.mu0);
  positive("beta", o.beta);
  positive("mu_max_factor", o.mu_max_factor);
  if (o.beta < 1.0) r.fail(key("beta"), "expected a number >= 1");
  if (o.mu_max_factor < 1.0) r.fail(key("mu_max_factor"), "expected a number >= 1");
  // The penalty reaches mu0 * mu_max_factor times a squared distance.
  if (!(o.mu0 * o.mu_max_factor <= 1e100))
    r.fail(key(r.find(j, "mu0") ? "mu0" : "mu_max_factor"),
           "mu0 times mu_max_factor must be at most 1e100 (the penalty would overflow)");
  count("max_penalty_iterations", o.max_penalty_iterations, 1);
  positiveLen("initial_step", o.initial_step);
  positive("armijo_sigma", o.armijo_sigma);
  if (o.armijo_sigma >= 1.0) r.fail(key("armijo_sigma"), "expected a number in (0, 1)");
  count("max_iterations", o.max_iterations, 1);
  if (const Json* v = r.find(j, "function_tolerance"))
    o.function_tolerance = r.nonNegative(*v, key("function_tolerance"));
  positiveLen("gradient_step", o.gradient_step);
  positiveLen("gradient_step_rotation", o.gradient_step_rotation);
  positiveLen("barrier_distance", o.barrier_distance);
  positiveLen("validation_tolerance", o.validation_tolerance);
  positive("tip_fraction", o.tip_fraction);
  if (o.tip_fraction > 1.0) r.fail(key("tip_fraction"), "expected a number in (0, 1]");
  if (const Json* v = r.find(j, "cost_settle"))
    o.cost_settle = r.nonNegative(*v, key("cost_settle"));
  count("sqp_evaluations", o.sqp_evaluations, 1);
  count("patience", o.patience, 0);
  count("global_samples", o.global_samples, 0);
  count("global_candidates", o.global_candidates, 1);
  count("global_starts", o.global_starts, 0);
  if (const Json* v = r.find(j, "far_field_opening"))
    o.far_field_opening = r.nonNegative(*v, key("far_field_opening"));
  count("far_field_min_obstacles", o.far_field_min_obstacles, 0);
  count("threads", o.threads, 1);
  if (const Json* v = r.find(j, "distance_fields"))
    o.distance_fields = r.boolean(*v, key("distance_fields"));
  if (const Json* v = r.find(j, "allow_unstable"))
    o.allow_unstable = r.boolean(*v, key("allow_unstable"));
  positiveLen("field_cell", o.field_cell);
  positiveLen("field_margin", o.field_margin);
  if (const Json* v = r.find(j, "field_max_nodes"))
    o.field_max_nodes = static_cast<int>(r.integer(*v, key("field_max_nodes"), 8, 1 << 28));
  if (const Json* v = r.find(j, "field_cache"); v != nullptr && v->is_boolean()) {
    o.use_field_cache = v->get<bool>();  // true: the default folder; false: no cache
  } else if (v != nullptr) {
    if (!v->is_string())
      r.fail(key("field_cache"),
             std::string("expected a folder (string) or false, got ") + v->type_name());
    o.field_cache = r.string(*v, key("field_cache"));
    if (o.field_cache.empty()) r.fail(key("field_cache"), "expected a folder, got an empty string");
    o.field_cache =
        (std::filesystem::path(r.file()).parent_path() / o.field_cache).lexically_normal().string();
  }
}

// start.region (CONTRACT section 7), in scene units.
planner::EntryRegion parseRegion(const JsonReader& r, const Json& j, double scene_unit_in_cm,
                                 const std::filesystem::path& folder) {
  const std::string where = "start.region";
  r.object(j, where);
  const std::string key_type = JsonReader::child(where, "type");
  const std::string type = r.string(r.require(j, "type", where), key_type);
  planner::EntryRegion region;
  auto radius = [&]() {
    const std::string key = JsonReader::child(where, "radius");
    const Json& v = r.require(j, "radius", where);
    if (r.number(v, key) < 0.0) r.fail(key, "the radius is negative (" + describe(v) + ")");
    return length(r, v, key);
  };
  if (type == "sphere") {
    r.warnUnknown(j, where, {"type", "center", "radius"});
    region.kind = planner::EntryRegion::Kind::kSphere;
    region.center = point(r, r.require(j, "center", where), JsonReader::child(where, "center"));
    region.radius = radius();
  } else if (type == "disc") {
    r.warnUnknown(j, where, {"type", "center", "normal", "radius"});
    region.kind = planner::EntryRegion::Kind::kDisc;
    region.center = point(r, r.require(j, "center", where), JsonReader::child(where, "center"));
    const std::string key_normal = JsonReader::child(where, "normal");
    region.normal = point(r, r.require(j, "normal", where), key_normal);
    if (!(region.normal.norm() > 1e-12)) r.fail(key_normal, "the normal is zero");
    region.normal.normalize();
    region.radius = radius();
  } else if (type == "points") {
    r.warnUnknown(j, where, {"type", "points"});
    region.kind = planner::EntryRegion::Kind::kPoints;
    const std::string key = JsonReader::child(where, "points");
    const Json& list = r.array(r.require(j, "points", where), key);
    if (list.empty()) r.fail(key, "expected at least one point, got an empty list");
    for (std::size_t i = 0; i < list.size(); ++i)
      region.points.push_back(point(r, list[i], JsonReader::element(key, i)));
  } else if (type == "mesh") {
    r.warnUnknown(j, where, {"type", "file", "units", "transform"});
    region.kind = planner::EntryRegion::Kind::kMesh;
    const std::string key_file = JsonReader::child(where, "file");
    const std::string written = r.string(r.require(j, "file", where), key_file);
    if (written.empty()) r.fail(key_file, "empty path");
    const std::filesystem::path p(written);
    const std::string path = (p.is_absolute() ? p : folder / p).lexically_normal().string();
    double file_unit_in_cm = scene_unit_in_cm;
    if (const Json* v = r.find(j, "units"))
      unitsOf(r, *v, JsonReader::child(where, "units"), file_unit_in_cm);
    Eigen::Matrix4d transform = Eigen::Matrix4d::Identity();
    if (const Json* v = r.find(j, "transform"))
      transform = parseTransform(r, *v, JsonReader::child(where, "transform"));
    geometry::TriangleMesh mesh;
    try {
      mesh = geometry::readMeshFile(path);
    } catch (const InputError& e) {
      r.fail(key_file, e.what());
    }
    geometry::transformMesh(mesh, file_unit_in_cm / scene_unit_in_cm, transform);
    if (mesh.triangles.empty()) r.fail(key_file, path + ": the patch has no triangles");
    for (const Eigen::Vector3d& v : mesh.vertices)
      if (!(v.cwiseAbs().maxCoeff() <= kMaxSceneMagnitude))
        r.fail(key_file, path + ": a vertex lies beyond 1e9 scene units once scaled");
    region.points = std::move(mesh.vertices);
    region.triangles = std::move(mesh.triangles);
  } else {
    r.fail(key_type, "unknown region type \"" + type +
                         "\" (expected \"sphere\", \"disc\", \"points\" or \"mesh\")");
  }
  return region;
}

}  // namespace

Scene parseScene(const std::string& text, const std::string& path) {
  const JsonReader r(path);
  const Json root = r.parse(text);
  if (!root.is_object())
    r.fail("", "expected a JSON object at the top level, got " + describe(root));
  r.warnUnknown(root, "",
                {"name", "units", "robot", "start", "clearance", "obstacles", "target", "targets",
                 "planner"});
  Scene scene;
  scene.file = path;
  scene.name = std::filesystem::path(path).stem().string();
  if (const Json* v = r.find(root, "name")) scene.name = r.string(*v, "name");
  if (const Json* v = r.find(root, "units"))
    scene.units = unitsOf(r, *v, "units", scene.unit_in_cm);

  const Json& robot = r.object(r.require(root, "robot", ""), "robot");
  r.warnUnknown(robot, "robot", {"tubes", "model", "integration_tolerance", "max_step"});
  if (const Json* v = r.find(robot, "model")) {
    scene.model = r.string(*v, "robot.model");
    if (scene.model != "circular" && scene.model != "bending" && scene.model != "cosserat")
      r.fail("robot.model", "unknown model \"" + scene.model +
                                "\" (expected \"circular\", \"bending\" or \"cosserat\")");
  }
  for (const char* k : {"integration_tolerance", "max_step"})
    if (r.find(robot, k) != nullptr && scene.model != "cosserat")
      r.fail(JsonReader::child("robot", k), "only the \"cosserat\" model takes this key");
  if (const Json* v = r.find(robot, "integration_tolerance")) {
    scene.cosserat.tolerance = r.positive(*v, "robot.integration_tolerance");
    if (!(scene.cosserat.tolerance >= 1e-14 && scene.cosserat.tolerance <= 1e-2))
      r.fail("robot.integration_tolerance", describe(*v) + " is outside [1e-14, 1e-2]");
  }
  if (const Json* v = r.find(robot, "max_step"))
    scene.cosserat.max_step = positiveLength(r, *v, "robot.max_step");
  const Json& tubes = r.array(r.require(robot, "tubes", "robot"), "robot.tubes");
  if (tubes.empty()) r.fail("robot.tubes", "expected at least one tube, got none");
  if (scene.model == "circular") {
    for (std::size_t i = 0; i < tubes.size(); ++i)
      scene.tubes.push_back(parseTube(r, tubes[i], JsonReader::element("robot.tubes", i), i));
  } else {
    for (std::size_t i = 0; i < tubes.size(); ++i) {
      const std::string where = JsonReader::element("robot.tubes", i);
      scene.physical_tubes.push_back(parsePhysicalTube(r, tubes[i], where, i));
      const kinematics::PhysicalTube& t = scene.physical_tubes.back();
      if (i > 0 && t.length < scene.physical_tubes[i - 1].length)
        r.fail(JsonReader::child(where, "length"),
               "tube " + std::to_string(i + 1) + " is shorter than tube " + std::to_string(i) +
                   " around it, so its tip can never reach beyond that one's");
    }
    try {
      const kinematics::PhysicalTubeSet set(scene.physical_tubes);
      for (std::size_t i = 0; i < set.size(); ++i) scene.tubes.push_back(set.view(i));
    } catch (const std::invalid_argument& e) {
      r.fail("robot.tubes", e.what());
    }
  }

  const Json& start = r.object(r.require(root, "start", ""), "start");
  r.warnUnknown(start, "start", {"position", "direction", "reference", "region", "direction_cone"});
  const Eigen::Vector3d position =
      point(r, r.require(start, "position", "start"), "start.position");
  const Eigen::Vector3d direction =
      point(r, r.require(start, "direction", "start"), "start.direction");
  if (!(direction.norm() > 1e-12)) r.fail("start.direction", "the direction is zero");
  if (const Json* v = r.find(start, "reference")) {
    const Eigen::Vector3d reference = point(r, *v, "start.reference");
    const Eigen::Vector3d z = direction.normalized();
    if (!((reference - reference.dot(z) * z).norm() > 1e-9 * std::max(1.0, reference.norm())))
      r.fail("start.reference", reference.norm() > 0.0
                                    ? "the reference is parallel to the direction"
                                    : "the reference is zero");
    scene.base = kinematics::BasePose::fromDirection(position, direction, &reference);
  } else {
    scene.base = kinematics::BasePose::fromDirection(position, direction);
  }
  // A free entry (CONTRACT section 7): the pose left to the planner.
  std::shared_ptr<const planner::EntrySpace> entry;
  {
    std::optional<planner::EntryRegion> region;
    if (const Json* v = r.find(start, "region"))
      region = parseRegion(r, *v, scene.unit_in_cm, std::filesystem::path(path).parent_path());
    double cone = 0.0;
    if (const Json* v = r.find(start, "direction_cone")) {
      const double degrees = r.number(*v, "start.direction_cone");
      if (!(degrees >= 0.0 && degrees < 180.0))
        r.fail("start.direction_cone",
               describe(*v) +
                   " is outside [0, 180): the largest angle, in degrees, between the "
                   "insertion direction and start.direction");
      cone = degrees * kPi / 180.0;
    }
    std::optional<Eigen::Vector3d> reference;
    if (const Json* v = r.find(start, "reference")) reference = point(r, *v, "start.reference");
    if (region || cone > 0.0) {
      entry = std::make_shared<const planner::EntrySpace>(planner::EntryPose{position, direction},
                                                          reference, std::move(region), cone);
      // The same tolerance validation allows (EntrySpace::positionTolerance).
      const double off = entry->region() ? entry->region()->distance(position) : 0.0;
      if (!(off <= entry->positionTolerance())) {
        std::ostringstream what;
        what << "the nominal entry (" << position.x() << ", " << position.y() << ", "
             << position.z() << ") lies " << off << " " << scene.units
             << " outside start.region; start.position must lie inside it";
        r.fail("start.position", what.str());
      }
    }
  }

  if (const Json* v = r.find(root, "clearance")) scene.clearance = length(r, *v, "clearance");

  const std::filesystem::path folder = std::filesystem::path(path).parent_path();
  if (const Json* v = r.find(root, "obstacles")) {
    r.array(*v, "obstacles");
    for (std::size_t i = 0; i < v->size(); ++i)
      scene.obstacles.push_back(parseObstacle(r, (*v)[i], JsonReader::element("obstacles", i), i,
                                              scene.unit_in_cm, folder));
  }

  if (const Json* v = r.find(root, "target")) scene.target = point(r, *v, "target");
  if (const Json* v = r.find(root, "targets")) {
    r.array(*v, "targets");
    for (std::size_t i = 0; i < v->size(); ++i)
      scene.targets.push_back(point(r, (*v)[i], JsonReader::element("targets", i)));
  }

  scene.planner = planner::PlannerOptions::forUnits(scene.unit_in_cm);
  if (const Json* v = r.find(root, "planner")) parsePlanner(r, *v, scene.planner);
  scene.planner.entry = std::move(entry);
  return scene;
}

std::vector<std::string> plannerKeys() { return {kPlannerKeys.begin(), kPlannerKeys.end()}; }

Scene loadScene(const std::string& path) { return parseScene(readFile(path), path); }

std::unique_ptr<kinematics::KinematicModel> robotModel(const Scene& scene) {
  if (scene.model == "bending")
    return std::make_unique<kinematics::BendingModel>(scene.physical_tubes, scene.base);
  if (scene.model == "cosserat")
    return std::make_unique<kinematics::CosseratModel>(scene.physical_tubes, scene.base,
                                                       scene.cosserat);
  return std::make_unique<kinematics::CircularArcModel>(scene.tubes, scene.base);
}

std::vector<Eigen::Vector3d> batchTargets(const Scene& scene) {
  if (!scene.targets.empty()) return scene.targets;
  if (scene.target) return {*scene.target};
  return {};
}

}  // namespace cannula::io
