// End to end: the example scene with its spheres replaced by closed meshes
// containing them (one binary STL in mm inside the cm scene) or by
// tetrahedral meshes containing them (one Gmsh file in m) plans the target,
// and every plan is also valid against the original spheres.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cannula/evaluation/problem.h"
#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/sphere.h"
#include "cannula/planner/validation.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::planner {
namespace {

using evaluation::loadProblem;
using evaluation::Problem;

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

enum class Kind { kStl, kTetMesh };

// 80 triangles a sphere: FCL point queries cost tens of microseconds, and
// planning asks millions of them.
constexpr int kLevel = 1;

void planEveryTargetValidAgainstTheSpheres(Kind kind) {
  test::TempDir dir;
  auto scene = nlohmann::json::parse(test::readText(kExample));
  scene["planner"]["method"] = "sqp";
  ASSERT_EQ(scene["units"], "cm");
  std::vector<std::shared_ptr<const geometry::Obstacle>> spheres;
  // An icosphere about the origin, scaled so that its inradius is 2 %
  // above the sphere's radius: the mesh contains the ball.
  const geometry::TriangleMesh unit = test::icosphere(kLevel, 1.0);
  const double inradius = test::minDistanceToTriangles(unit, Eigen::Vector3d::Zero());
  // All six in one file (segmented anatomy comes as one mesh of several
  // components): one FCL query per point instead of six, since far
  // components are pruned by the BVH. The file is placed by `transform` (cm).
  const Eigen::Vector3d shift(1.0, -2.0, 0.5);  // cm, undone by the transform
  geometry::TriangleMesh all;
  geometry::TetMesh all_tets;
  for (const auto& o : scene["obstacles"]) {
    ASSERT_EQ(o["type"], "sphere");
    const Eigen::Vector3d c(o["center"][0].get<double>(), o["center"][1].get<double>(),
                            o["center"][2].get<double>());
    const double r = o["radius"].get<double>();
    spheres.push_back(std::make_shared<geometry::Sphere>(c, r));
    const double R_cm = 1.02 * r / inradius;
    const double unit_cm = kind == Kind::kStl ? 10.0 : 0.01;  // file units (mm, m) per cm
    const geometry::TriangleMesh m = test::icosphere(kLevel, R_cm * unit_cm, (c - shift) * unit_cm);
    if (kind == Kind::kStl) {
      const int base = static_cast<int>(all.vertices.size());
      all.vertices.insert(all.vertices.end(), m.vertices.begin(), m.vertices.end());
      for (const auto& t : m.triangles)
        all.triangles.push_back({base + t[0], base + t[1], base + t[2]});
    } else {
      const geometry::TetMesh t = test::coneTetrahedra(m, (c - shift) * unit_cm);
      const int base = static_cast<int>(all_tets.nodes.size());
      all_tets.nodes.insert(all_tets.nodes.end(), t.nodes.begin(), t.nodes.end());
      for (const auto& k : t.tets)
        all_tets.tets.push_back({base + k[0], base + k[1], base + k[2], base + k[3]});
    }
  }
  nlohmann::json entry = {{"name", "anatomy"}};
  entry["transform"] = {
      {1, 0, 0, shift.x()}, {0, 1, 0, shift.y()}, {0, 0, 1, shift.z()}, {0, 0, 0, 1}};
  if (kind == Kind::kStl) {
    test::writeStl(dir.file("anatomy.stl"), all, true);
    entry.update({{"type", "mesh"}, {"file", "anatomy.stl"}, {"units", "mm"}});
  } else {
    test::writeMsh(dir.file("anatomy.msh"), all_tets, "4.1");
    entry.update({{"type", "tetmesh"}, {"file", "anatomy.msh"}, {"units", "m"}});
  }
  auto obstacles = nlohmann::json::array({entry});
  scene["obstacles"] = obstacles;
  std::ofstream(dir.file("meshes.json")) << scene.dump();

  const auto problem = loadProblem(dir.file("meshes.json"));
  ASSERT_EQ(problem->obstacles.size(), 1u);
  // The optimizer sees the mesh through a distance field (sqp's default);
  // validation below and in the planner sees the mesh itself.
  ASSERT_EQ(problem->fields.size(), 1u);
  EXPECT_EQ(problem->fields[0].method, geometry::FieldMethod::kTriangles);
  EXPECT_NE(dynamic_cast<const geometry::DistanceField*>(&problem->cost_obstacles[0]), nullptr);
  EXPECT_EQ(dynamic_cast<const geometry::DistanceField*>(&problem->obstacles[0]), nullptr);
  {
    // Neither the paper method nor distance_fields = false uses one.
    for (const char* key : {"method", "distance_fields"}) {
      auto other = scene;
      if (std::string(key) == "method")
        other["planner"]["method"] = "paper";
      else
        other["planner"]["distance_fields"] = false;
      std::ofstream(dir.file("other.json")) << other.dump();
      const auto without = loadProblem(dir.file("other.json"));
      EXPECT_TRUE(without->fields.empty()) << key;
      EXPECT_EQ(&without->cost_obstacles[0], &without->obstacles[0]) << key;
    }
    // Nor a Problem built for work that never plans (export, render).
    evaluation::ProblemOptions no_fields;
    no_fields.distance_fields = false;
    const auto unplanned = loadProblem(dir.file("meshes.json"), no_fields);
    EXPECT_TRUE(unplanned->fields.empty());
    EXPECT_EQ(&unplanned->cost_obstacles[0], &unplanned->obstacles[0]);
    // The default cache folder (the command line's CANNULA_FIELD_CACHE) is
    // used when the scene names none: the field is written there, then read.
    evaluation::ProblemOptions cached;
    cached.default_field_cache = dir.file("cache");
    std::filesystem::create_directories(cached.default_field_cache);
    const auto first = loadProblem(dir.file("meshes.json"), cached);
    ASSERT_EQ(first->fields.size(), 1u);
    EXPECT_FALSE(first->fields[0].from_cache);
    EXPECT_FALSE(std::filesystem::is_empty(cached.default_field_cache));
    const auto second = loadProblem(dir.file("meshes.json"), cached);
    ASSERT_EQ(second->fields.size(), 1u);
    EXPECT_TRUE(second->fields[0].from_cache);
    // A `mesh` obstacle's preprocessed mesh is cached beside its field
    // (tetrahedral meshes are not cached).
    const auto meshes = std::count_if(
        second->scene.obstacles.begin(), second->scene.obstacles.end(),
        [](const geometry::ObstacleSpec& o) { return o.kind == geometry::ObstacleKind::kMesh; });
    EXPECT_EQ(std::count_if(std::filesystem::directory_iterator(cached.default_field_cache),
                            std::filesystem::directory_iterator(),
                            [](const auto& e) { return e.path().extension() == ".mesh"; }),
              meshes);
    // Turned off by the options (--no-field-cache) or the scene (false):
    // nothing read, nothing written.
    evaluation::ProblemOptions off = cached;
    off.default_field_cache = dir.file("off-cache");
    off.field_cache = false;
    const auto unused = loadProblem(dir.file("meshes.json"), off);
    ASSERT_EQ(unused->fields.size(), 1u);
    EXPECT_FALSE(unused->fields[0].from_cache);
    EXPECT_TRUE(unused->fields[0].cache_file.empty());
    auto no_cache = scene;
    no_cache["planner"]["field_cache"] = false;
    std::ofstream(dir.file("no-cache.json")) << no_cache.dump();
    off.field_cache = true;
    const auto scene_off = loadProblem(dir.file("no-cache.json"), off);
    ASSERT_EQ(scene_off->fields.size(), 1u);
    EXPECT_FALSE(scene_off->fields[0].from_cache);
    EXPECT_FALSE(std::filesystem::exists(off.default_field_cache));
  }
  const auto& mesh = dynamic_cast<const geometry::MeshObstacle&>(problem->obstacles[0]);
  EXPECT_TRUE(mesh.closed());
  EXPECT_EQ(mesh.type(), kind == Kind::kStl ? "mesh" : "tetmesh");
  for (const auto& sphere : spheres) {
    // The mesh contains the sphere: at its centre it is at least as deep.
    const auto& s = dynamic_cast<const geometry::Sphere&>(*sphere);
    EXPECT_LE(mesh.signedDistance(s.center()), -s.radius());
  }
  const geometry::ObstacleSet original(spheres);
  // Every target, with the "sqp" method: FCL point queries cost tens of
  // microseconds, and the paper's method (which passes too) asks millions.
  ASSERT_EQ(problem->scene.targets.size(), 4u);
  for (const Eigen::Vector3d& target : problem->scene.targets) {
    const PlanResult plan = problem->planner.plan(target);
    ASSERT_TRUE(plan.success()) << target.transpose() << ": " << plan.reason;
    ValidationOptions o;
    o.tolerance = problem->scene.planner.tolerance;
    o.clearance = problem->scene.clearance;
    o.spacing = 0.05;
    const ValidationReport against_meshes =
        validate(problem->model, problem->obstacles, plan.q, target, o);
    EXPECT_TRUE(against_meshes.valid) << against_meshes.reason;
    const ValidationReport against_spheres = validate(problem->model, original, plan.q, target, o);
    EXPECT_TRUE(against_spheres.valid) << target.transpose() << ": " << against_spheres.reason;
    // The meshes contain the spheres: they never leave more room than those do.
    EXPECT_LE(against_meshes.min_clearance, against_spheres.min_clearance + 1e-3);
  }
}

TEST(MeshScenes, ExampleWithStlMeshesInMmPlansValidAgainstTheSpheres) {
  planEveryTargetValidAgainstTheSpheres(Kind::kStl);
}

TEST(MeshScenes, ExampleWithTetMeshesInMPlansValidAgainstTheSpheres) {
  planEveryTargetValidAgainstTheSpheres(Kind::kTetMesh);
}

}  // namespace
}  // namespace cannula::planner
