#include "fuzz_targets.h"

#include <fcntl.h>
#include <octomap/OcTree.h>
#include <stdlib.h>
#include <unistd.h>

#include <Eigen/Core>
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <typeinfo>

#include "cannula/core/error.h"
#include "cannula/evaluation/problem.h"
#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/loader.h"
#include "cannula/io/scene.h"
#include "cannula/kinematics/kinematic_model.h"
#include "geometry/mesh_test_util.h"
#include "octree_test_util.h"

namespace cannula::fuzz {

namespace {

namespace fs = std::filesystem;

struct TargetInfo {
  const char* name;
  const char* extension;  // of the file the input is written to
  const char* type;       // obstacle type, or "" for the scene targets
};

// The order of targetNames(). .bt and .ot are recognised by their first
// line, not their extension; they are two targets for two seed corpora.
constexpr TargetInfo kTargets[] = {
    {"scene_parse", "json", ""},           {"scene_plan", "json", ""},
    {"mesh_stl", "stl", "mesh"},           {"mesh_ply", "ply", "mesh"},
    {"mesh_off", "off", "mesh"},           {"mesh_obj", "obj", "mesh"},
    {"mesh_vtk", "vtk", "mesh"},           {"mesh_vtp", "vtp", "mesh"},
    {"tetmesh_tetgen", "node", "tetmesh"}, {"tetmesh_msh", "msh", "tetmesh"},
    {"tetmesh_vtk", "vtk", "tetmesh"},     {"tetmesh_vtu", "vtu", "tetmesh"},
    {"octree_bt", "bt", "octomap"},        {"octree_ot", "ot", "octomap"},
    {"points_ply", "ply", "points"},       {"points_xyz", "xyz", "points"},
    {"labelmap_nii", "nii", "labelmap"},   {"labelmap_niigz", "nii.gz", "labelmap"},
    {"labelmap_nrrd", "nrrd", "labelmap"}, {"labelmap_mha", "mha", "labelmap"},
};

const TargetInfo* findTarget(const std::string& name) {
  for (const TargetInfo& t : kTargets)
    if (name == t.name) return &t;
  return nullptr;
}

// The harness itself failing (cannot write its scratch files) is neither a
// finding nor an input's fault: stop loudly.
[[noreturn]] void harnessFailure(const std::string& what) {
  std::fprintf(stderr, "cannula fuzz harness: %s\n", what.c_str());
  std::abort();
}

void writeBytes(const std::string& path, const char* data, std::size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(data, static_cast<std::streamsize>(size));
  out.close();
  if (!out) harnessFailure("cannot write " + path);
}

volatile double g_sink = 0.0;  // keeps the queries' results alive

// What a planner asks of a loaded obstacle: point queries inside, outside
// and at the origin, and a small distance field (the optimizer's stand-in;
// options as a scene in cm sets them, with a smaller node budget).
void exercise(const geometry::Obstacle& obstacle) {
  const geometry::Aabb box = obstacle.bounds();
  const Eigen::Vector3d centre = 0.5 * (box.min + box.max);
  const Eigen::Vector3d extent = box.max - box.min;
  const Eigen::Vector3d points[] = {centre, box.min - 0.25 * extent, box.max + 0.25 * extent,
                                    Eigen::Vector3d::Zero(),
                                    Eigen::Vector3d(box.min.x(), centre.y(), centre.z())};
  double sum = 0.0;
  for (const Eigen::Vector3d& p : points) {
    sum += obstacle.signedDistance(p);
    sum += obstacle.distance(p).distance;
  }
  geometry::DistanceFieldOptions options;
  options.cell = 0.1;
  options.margin = 1.0;
  options.max_nodes = 64;
  const auto field = geometry::DistanceField::build(obstacle, options);
  for (const Eigen::Vector3d& p : points) sum += field->signedDistance(p);
  g_sink = sum;
}

void runObstacle(const TargetInfo& target, const std::string& path) {
  geometry::ObstacleSpec spec;
  spec.kind = *geometry::parseObstacleKind(target.type);
  spec.source = geometry::FileSource{};
  spec.name = target.name;
  spec.key = "obstacles[0]";
  spec.file()->path = path;
  spec.file()->path_as_written = path;
  spec.file()->radius = 0.5;  // points: the balls' radius (the scene's key)
  exercise(*geometry::loadObstacle(spec));
}

void runSceneParse(const std::string& text, const std::string& path) {
  const io::Scene scene = io::parseScene(text, path);
  const std::vector<Eigen::Vector3d> targets = io::batchTargets(scene);
  const kinematics::CircularArcModel model(scene.tubes, scene.base);
  kinematics::Configuration q = kinematics::Configuration::Zero(model.dof());
  for (std::size_t i = 0; i < model.tubeCount(); ++i) q[2 * i] = model.tube(i).min_length;
  g_sink = model.backbone(q).tip().sum() + static_cast<double>(targets.size());
}

// The scene as `cannula plan` takes it (obstacles loaded, distance fields
// built), planning its first target with the work per input capped so that a
// slow input is a slow input, not a hang: at most 2 restarts, 50 SQP
// evaluations or gradient descent iterations, 2 penalty solves, 2 threads,
// fields of at most 2^10 nodes, and no field cache (a scene's field_cache
// could name any folder).
void runScenePlan(const std::string& text, const std::string& path) {
  io::Scene scene = io::parseScene(text, path);
  planner::PlannerOptions& o = scene.planner;
  o.restarts = std::min(o.restarts, 2);
  o.max_restarts = o.restarts;
  o.sqp_evaluations = std::min(o.sqp_evaluations, 50);
  o.max_iterations = std::min(o.max_iterations, 50);
  o.max_penalty_iterations = std::min(o.max_penalty_iterations, 2);
  o.threads = std::min(o.threads, 2);
  o.field_max_nodes = std::min(o.field_max_nodes, 1 << 10);
  o.global_samples = std::min(o.global_samples, 1024);  // cosserat: a solve per sample
  o.field_cache.clear();
  const evaluation::Problem problem(std::move(scene));
  const std::vector<Eigen::Vector3d> targets = io::batchTargets(problem.scene);
  if (targets.empty()) return;
  const planner::PlanResult plan = problem.planner.plan(targets.front());
  g_sink = plan.cost;
}

void sampleFilesOnce(const std::string& folder) {
  static bool written = false;
  if (written) return;
  writeSampleFiles(folder);
  written = true;
}

std::string g_scratch;  // for removeScratch, which runs at exit

void removeScratch() {
  std::error_code ec;
  fs::remove_all(g_scratch, ec);
}

}  // namespace

const std::vector<std::string>& targetNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const TargetInfo& t : kTargets) v.emplace_back(t.name);
    return v;
  }();
  return names;
}

bool isTarget(const std::string& name) { return findTarget(name) != nullptr; }

const std::string& scratchFolder() {
  static const std::string folder = [] {
    const char* tmp = std::getenv("TMPDIR");
    std::string pattern = std::string(tmp && *tmp ? tmp : "/tmp") + "/cannula-fuzz-XXXXXX";
    if (!mkdtemp(pattern.data())) harnessFailure("cannot create a folder " + pattern);
    g_scratch = pattern;
    std::atexit(removeScratch);
    return pattern;
  }();
  return folder;
}

Result runInput(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const TargetInfo* target = findTarget(name);
  if (!target) harnessFailure("unknown target " + name);
  // A field cache named by the environment would be read and written.
  unsetenv("CANNULA_FIELD_CACHE");
  const std::string& folder = scratchFolder();
  const char* bytes = reinterpret_cast<const char*>(data);
  Result result;
  try {
    if (target->type[0] == '\0') {
      sampleFilesOnce(folder);
      const std::string path = folder + "/scene.json";
      const std::string text(bytes, size);
      writeBytes(path, bytes, size);  // for messages, and an obstacle may name the scene itself
      if (name == "scene_parse")
        runSceneParse(text, path);
      else
        runScenePlan(text, path);
    } else if (name == "tetmesh_tetgen") {
      const std::string all(bytes, size);
      const std::size_t cut = all.find(kTetGenSeparator);
      const std::string node = all.substr(0, cut);
      const std::string ele =
          cut == std::string::npos ? "" : all.substr(cut + std::string(kTetGenSeparator).size());
      writeBytes(folder + "/input.node", node.data(), node.size());
      writeBytes(folder + "/input.ele", ele.data(), ele.size());
      runObstacle(*target, folder + "/input.node");
    } else {
      const std::string path = folder + "/input." + target->extension;
      writeBytes(path, bytes, size);
      runObstacle(*target, path);
    }
  } catch (const InputError& e) {
    result = {Outcome::kInputError, e.what()};
  } catch (const std::exception& e) {
    result = {Outcome::kOtherException, std::string(typeid(e).name()) + ": " + e.what()};
  } catch (...) {
    result = {Outcome::kOtherException, "an exception of unknown type"};
  }
  return result;
}

std::string verdict(const Result& r) {
  switch (r.outcome) {
    case Outcome::kAccepted:
      return "";
    case Outcome::kOtherException:
      return "not an InputError (the command line would exit 1, not 2): " + r.message;
    case Outcome::kInputError:
      if (r.message.empty()) return "InputError with an empty message";
      if (r.message.find_first_of("\r\n") != std::string::npos)
        return "InputError message is not one line: " + r.message;
      if (r.message.find(scratchFolder()) == std::string::npos)
        return "InputError message names no file: " + r.message;
      return "";
  }
  return "unknown outcome";
}

void writeSampleFiles(const std::string& folder) {
  fs::create_directories(folder);
  const auto at = [&](const char* name) { return (fs::path(folder) / name).string(); };
  const geometry::TriangleMesh sphere = test::icosphere(1, 1.0);
  test::writeStl(at("sphere.stl"), sphere, false);
  test::writeStl(at("sphere-binary.stl"), sphere, true);
  test::writePly(at("sphere.ply"), sphere);
  test::writeOff(at("sphere.off"), sphere);
  test::writeObj(at("sphere.obj"), sphere);
  const geometry::TetMesh tets =
      test::coneTetrahedra(test::icosphere(0, 1.0), Eigen::Vector3d::Zero());
  test::writeMsh(at("sphere.msh"), tets, "2.2");
  test::writeMsh(at("sphere-41.msh"), tets, "4.1");
  test::writeTetGen(at("sphere"), tets);
  test::writeVtk(at("sphere.vtk"), tets, false);
  octomap::OcTree tree(0.25);
  const test::VoxelGrid grid =
      test::voxelise(tree, {{Eigen::Vector3d::Zero(), 1.0}}, test::Voxelise::kCenterInside, 1);
  test::fill(tree, grid.occupied, grid.free);
  // OctoMap reports its writes on standard error (builds without NDEBUG).
  std::fflush(stderr);
  const int saved = dup(STDERR_FILENO);
  const int null = open("/dev/null", O_WRONLY);
  if (null >= 0) dup2(null, STDERR_FILENO);
  const bool written = tree.writeBinary(at("ball.bt")) && tree.write(at("ball.ot"));
  std::fflush(stderr);
  if (saved >= 0) dup2(saved, STDERR_FILENO);
  if (saved >= 0) close(saved);
  if (null >= 0) close(null);
  if (!written) harnessFailure("cannot write the octree samples in " + folder);
}

}  // namespace cannula::fuzz
