#include "cannula/evaluation/problem.h"

#include <algorithm>
#include <cstdlib>
#include <memory>
#include <optional>
#include <sstream>

#include "cannula/core/error.h"
#include "cannula/geometry/loader.h"
#include "cannula/planner/entry_space.h"
#include "cannula/planner/tip_table.h"

namespace cannula::evaluation {

namespace {

bool buildsFields(const io::Scene& scene, const ProblemOptions& options) {
  const PlannerOptions& o = scene.planner;
  return o.method != planner::Method::kPaper && o.distance_fields && options.distance_fields;
}

// The restarts' entries a free entry's lumen check tries (EntrySpace::pose
// of restarts 1, 2, ...: spread over the region, a point list's points in
// farthest-point order).
constexpr int kLumenEntryProbes = 256;

bool someEntryInside(const planner::EntrySpace& space, std::uint64_t seed,
                     const geometry::Obstacle& lumen) {
  for (int r = 1; r <= kLumenEntryProbes; ++r)
    if (lumen.signedDistance(space.pose(seed, r).position) > 0.0) return true;
  return false;
}

geometry::ObstacleSet exactObstacles(const io::Scene& scene, const ProblemOptions& options) {
  const DiskCache cache = problemCache(scene, options);
  if (options.progress && !scene.obstacles.empty())
    options.progress("loading " + std::to_string(scene.obstacles.size()) +
                     (scene.obstacles.size() == 1 ? " obstacle" : " obstacles"));
  geometry::ObstacleSet obstacles = geometry::loadObstacles(scene.obstacles, &cache);
  // A lumen (free_inside) is entered from inside: an entry outside it, or on
  // its wall, is a mistake in the scene (a sign or a file the wrong way
  // round), not a planning problem. With a free entry (CONTRACT section 7)
  // the planner chooses the entry in start.region: the nominal one may lie
  // outside as long as some entry the restarts start from lies inside.
  const Eigen::Vector3d& entry = scene.base.p_WB;
  const planner::EntrySpace* space = scene.planner.entry.get();
  const bool region = space != nullptr && space->region().has_value();
  for (std::size_t j = 0; j < obstacles.size() && j < scene.obstacles.size(); ++j) {
    const geometry::FileSource* file = scene.obstacles[j].file();
    if (file == nullptr || !file->free_inside) continue;
    const double d = obstacles[j].signedDistance(entry);
    if (d > 0.0) continue;
    if (region && someEntryInside(*space, scene.planner.seed, obstacles[j])) continue;
    std::ostringstream what;
    what << "the entry is not inside the lumen \"" << scene.obstacles[j].name
         << "\" (free_inside): it lies " << -d << " " << scene.units
         << " outside its surface; the cannula must start inside it";
    if (region)
      what << " (and none of the first " << kLumenEntryProbes
           << " entries the planner would try in start.region is inside it)";
    throwInputError(scene.file, "start.position", what.str());
  }
  return obstacles;
}

geometry::ObstacleSet costObstacles(const io::Scene& scene, const ProblemOptions& options,
                                    const geometry::ObstacleSet& exact,
                                    std::vector<geometry::DistanceFieldInfo>* fields) {
  const PlannerOptions& o = scene.planner;
  if (!buildsFields(scene, options)) return exact;
  geometry::DistanceFieldOptions field;
  field.cell = o.field_cell;
  field.margin = o.field_margin;
  field.max_nodes = static_cast<std::size_t>(o.field_max_nodes);
  geometry::FieldProgress progress;
  if (options.progress)
    progress = [&](std::size_t done, std::size_t total, const std::string& obstacle) {
      const std::string count = std::to_string(done) + " of " + std::to_string(total) + " done";
      options.progress(obstacle.empty() ? "distance fields: " + count
                                        : "distance field of " + obstacle + " (" + count + ")");
    };
  return geometry::withDistanceFields(exact, scene.obstacles, field, problemCache(scene, options),
                                      fields, progress);
}

// The scene's planner options with the global stage's table of this robot:
// read from the cache (kind "tips") when there, else built and stored (so
// every later scene of the robot starts from it).
PlannerOptions withTipTable(const io::Scene& scene, const kinematics::KinematicModel& model,
                            const DiskCache& cache, const ProblemOptions& options) {
  PlannerOptions o = scene.planner;
  if (!planner::usesGlobalStage(o) || o.tip_table != nullptr) return o;
  const planner::TipTableOptions table = planner::tipTableOptions(o);
  const std::uint64_t key = planner::TipTable::keyFor(model, table);
  const std::string name = hexKey(key);
  if (const std::optional<std::string> bytes = cache.read(name, "tips")) {
    if (std::optional<planner::TipTable> t = planner::TipTable::deserialize(*bytes, key)) {
      o.tip_table = std::make_shared<const planner::TipTable>(std::move(*t));
      return o;
    }
    cache.remove(name, "tips");  // stale or corrupt: rebuilt below
  }
  if (options.progress)
    options.progress("the global stage's table of " + std::to_string(table.samples) +
                     " configurations");
  auto built = std::make_shared<const planner::TipTable>(
      planner::TipTable::build(model, table, std::max(1, o.threads)));
  if (cache.enabled()) cache.write(name, "tips", built->serialize());
  o.tip_table = std::move(built);
  return o;
}

}  // namespace

ProblemOptions environmentProblemOptions() {
  ProblemOptions options;
  const auto env = [](const char* name) {
    const char* v = std::getenv(name);
    return std::string(v != nullptr ? v : "");
  };
  const std::string folder = env("CANNULA_FIELD_CACHE");
  if (folder == "off") {
    options.field_cache = false;
  } else {
    options.default_field_cache =
        folder.empty() ? defaultCacheFolder(env("XDG_CACHE_HOME"), env("HOME")) : folder;
  }
  if (const std::string size = env("CANNULA_CACHE_SIZE"); !size.empty()) {
    const std::optional<std::uint64_t> bytes = parseByteSize(size);
    if (!bytes)
      throwInputError(
          "", "CANNULA_CACHE_SIZE",
          "expected a positive size such as 2G, 512M or 1073741824, got \"" + size + "\"");
    options.field_cache_max_bytes = *bytes;
  }
  return options;
}

// Only planning work caches: export and render (no fields) load meshes
// once and would only fill the cache.
DiskCache problemCache(const io::Scene& scene, const ProblemOptions& options) {
  const PlannerOptions& o = scene.planner;
  if (!options.field_cache || !o.use_field_cache || !buildsFields(scene, options))
    return DiskCache();
  return DiskCache(o.field_cache.empty() ? options.default_field_cache : o.field_cache,
                   options.field_cache_max_bytes);
}

// The global stage's tables share the cache folder (and its switches) with
// the fields, whether or not the scene has file-backed obstacles.
DiskCache tableCache(const io::Scene& scene, const ProblemOptions& options) {
  const PlannerOptions& o = scene.planner;
  if (!options.field_cache || !o.use_field_cache || !planner::usesGlobalStage(o))
    return DiskCache();
  return DiskCache(o.field_cache.empty() ? options.default_field_cache : o.field_cache,
                   options.field_cache_max_bytes);
}

namespace {

// The scene as the Problem keeps it: without a global stage when the
// options say the problem will not plan.
io::Scene problemScene(io::Scene scene, const ProblemOptions& options) {
  if (!options.global_stage) scene.planner.global_samples = 0;
  return scene;
}

}  // namespace

Problem::Problem(io::Scene s, const ProblemOptions& options)
    : scene(problemScene(std::move(s), options)),
      model_storage(io::robotModel(scene)),
      model(*model_storage),
      obstacles(exactObstacles(scene, options)),
      fields(),
      cost_obstacles(costObstacles(scene, options, obstacles, &fields)),
      planner(model, obstacles, cost_obstacles, scene.clearance,
              withTipTable(scene, model, tableCache(scene, options), options)) {}

std::unique_ptr<Problem> loadProblem(const std::string& path, const ProblemOptions& options) {
  return std::make_unique<Problem>(io::loadScene(path), options);
}

}  // namespace cannula::evaluation
