// The anatomy scenes of assets/anatomy: the committed scene files, and (when
// assets/anatomy/build.sh has been run) the generated obstacle files checked
// against the voxel masks they were made from (probe points the build script
// wrote to generated/summary.json).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cannula/evaluation/problem.h"
#include "cannula/geometry/complement_obstacle.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/io/scene.h"
#include "cannula/planner/entry_space.h"
#include "cannula/planner/validation.h"

namespace cannula {
namespace {

namespace fs = std::filesystem;

const std::string kAnatomyDir = std::string(CANNULA_ASSETS_DIR) + "/anatomy";

struct SceneCase {
  std::string file;
  std::vector<std::string> obstacle_types;
  std::vector<std::string> obstacle_files;  // as written in the scene
  std::size_t targets;
};

const std::vector<SceneCase>& sceneCases() {
  static const std::vector<SceneCase> cases = {
      {"brain-deep-targets.json",
       {"mesh", "tetmesh", "octomap"},
       {"generated/ventricles.stl", "generated/pallidum_r.ele", "generated/hippocampi.bt"},
       15},
      {"skull-ct.json", {"mesh"}, {"generated/skull.stl"}, 12},
      // The ventricles as a lumen (free_inside): the same mesh, entered from inside.
      {"ventricles-lumen.json", {"mesh"}, {"generated/ventricles.stl"}, 12},
      // Transnasal: a nostril disc on the same CT (the free-entry scene) and
      // its fixed twin; bone of the nose and skull base, cropped.
      {"skull-ct-transnasal.json", {"mesh"}, {"generated/nasal_bone.stl"}, 8},
      {"skull-ct-transnasal-fixed.json", {"mesh"}, {"generated/nasal_bone.stl"}, 8},
  };
  return cases;
}

// Every file an obstacle needs (a TetGen mesh is a .node and an .ele).
std::vector<std::string> neededFiles(const geometry::ObstacleSpec& spec) {
  std::vector<std::string> files = {spec.path()};
  if (fs::path(spec.path()).extension() == ".ele")
    files.push_back(fs::path(spec.path()).replace_extension(".node").string());
  return files;
}

std::string missingGenerated(const io::Scene& scene) {
  for (const auto& spec : scene.obstacles)
    for (const auto& f : neededFiles(spec))
      if (!fs::exists(f)) return f;
  const std::string summary = kAnatomyDir + "/generated/summary.json";
  if (!fs::exists(summary)) return summary;
  return "";
}

nlohmann::json readSummary() {
  std::ifstream in(kAnatomyDir + "/generated/summary.json");
  return nlohmann::json::parse(in);
}

nlohmann::json readJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

Eigen::Vector3d vec(const nlohmann::json& j) {
  return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()};
}

TEST(AnatomyScenes, SceneFilesParseWithTheExpectedContent) {
  for (const SceneCase& c : sceneCases()) {
    SCOPED_TRACE(c.file);
    const io::Scene scene = io::loadScene(kAnatomyDir + "/" + c.file);
    EXPECT_EQ(scene.units, "mm");
    ASSERT_EQ(scene.tubes.size(), 3u);
    ASSERT_EQ(scene.obstacles.size(), c.obstacle_types.size());
    double reach = 0.0;
    for (const auto& tube : scene.tubes) {
      EXPECT_GT(tube.outer_diameter, 0.0);
      reach += tube.max_length;
    }
    for (std::size_t i = 0; i < scene.obstacles.size(); ++i) {
      EXPECT_EQ(geometry::kindName(scene.obstacles[i].kind), c.obstacle_types[i]);
      ASSERT_NE(scene.obstacles[i].file(), nullptr);
      EXPECT_EQ(scene.obstacles[i].file()->path_as_written, c.obstacle_files[i]);
      EXPECT_EQ(fs::path(scene.obstacles[i].path()).lexically_normal(),
                fs::path(kAnatomyDir + "/" + c.obstacle_files[i]).lexically_normal());
      EXPECT_DOUBLE_EQ(scene.obstacles[i].file()->scale, 1.0);
    }
    ASSERT_EQ(scene.targets.size(), c.targets);
    ASSERT_TRUE(scene.target.has_value());
    EXPECT_EQ(*scene.target, scene.targets.front());
    // Every target lies within the robot's reach and ahead of the entry.
    const Eigen::Vector3d start = scene.base.p_WB;
    const Eigen::Vector3d dir = scene.base.R_WB.col(2);
    for (const auto& t : scene.targets) {
      EXPECT_LT((t - start).norm(), reach);
      EXPECT_GT((t - start).dot(dir), 0.0);
    }
    // The transnasal scene's entry is a disc in the nostril with a cone; its
    // fixed twin has neither.
    const nlohmann::json start_json = readJson(kAnatomyDir + "/" + c.file).at("start");
    const bool transnasal_free = c.file == "skull-ct-transnasal.json";
    EXPECT_EQ(scene.planner.entry != nullptr, transnasal_free);
    if (transnasal_free) {
      const nlohmann::json& region = start_json.at("region");
      EXPECT_EQ(region.at("type"), "disc");
      EXPECT_EQ(vec(region.at("center")), start);
      EXPECT_NEAR((vec(region.at("normal")).normalized() - dir).norm(), 0.0, 1e-5);
      // A few mm: inside the nostril, the outer tube fits around its rim.
      EXPECT_GE(region.at("radius").get<double>(), 0.5);
      EXPECT_LE(region.at("radius").get<double>(), 4.0);
      EXPECT_GE(start_json.at("direction_cone").get<double>(), 10.0);
      EXPECT_LE(start_json.at("direction_cone").get<double>(), 20.0);
    } else {
      EXPECT_FALSE(start_json.contains("region"));
      EXPECT_FALSE(start_json.contains("direction_cone"));
    }
  }
}

TEST(AnatomyScenes, GeneratedObstaclesAgreeWithTheirSourceMasks) {
  for (const SceneCase& c : sceneCases()) {
    SCOPED_TRACE(c.file);
    const io::Scene scene = io::loadScene(kAnatomyDir + "/" + c.file);
    const std::string missing = missingGenerated(scene);
    if (!missing.empty()) {
      // CI (scripts/test.sh) builds the data first and sets
      // CANNULA_REQUIRE_ANATOMY: there a missing file fails, never skips.
      if (std::getenv("CANNULA_REQUIRE_ANATOMY") != nullptr)
        FAIL() << missing << " is missing although CANNULA_REQUIRE_ANATOMY is set";
      GTEST_SKIP() << missing
                   << " is missing: run assets/anatomy/build.sh to generate the anatomy files";
    }
    const nlohmann::json summary = readSummary();
    const geometry::ObstacleSet obstacles = geometry::loadObstacles(scene.obstacles);
    ASSERT_EQ(obstacles.size(), scene.obstacles.size());
    for (std::size_t i = 0; i < obstacles.size(); ++i) {
      const std::string key = fs::path(scene.obstacles[i].path()).filename().string();
      SCOPED_TRACE(key);
      // A lumen is the complement of the mask's solid: the probes' signs flip.
      const bool lumen = scene.obstacles[i].file()->free_inside;
      const double sign = lumen ? -1.0 : 1.0;
      EXPECT_EQ(lumen, c.file == "ventricles-lumen.json");
      EXPECT_EQ(obstacles[i].boundedByBox(), !lumen);
      // Marching cubes of a padded mask gives closed surfaces: signed distances.
      const geometry::Obstacle& solid =
          lumen ? dynamic_cast<const geometry::ComplementObstacle&>(obstacles[i]).inner()
                : obstacles[i];
      if (const auto* mesh = dynamic_cast<const geometry::MeshObstacle*>(&solid)) {
        EXPECT_TRUE(mesh->closed());
      }
      const nlohmann::json& probes = summary.at(key).at("probes");
      ASSERT_GE(probes.at("inside").size(), 10u);
      ASSERT_GE(probes.at("outside").size(), 10u);
      // Inside points are >= 2 mm (skull: 1.5 mm) deep in the voxel mask;
      // the smoothed surface stays within about half a voxel of the mask's
      // boundary, so they are inside by a good margin.
      for (const auto& p : probes.at("inside"))
        EXPECT_LT(sign * obstacles[i].signedDistance(vec(p)), -0.5) << p;
      // Outside points are 2..5 mm from the mask (voxel centre to centre).
      for (const auto& p : probes.at("outside")) {
        const double d = sign * obstacles[i].signedDistance(vec(p));
        EXPECT_GT(d, 0.75) << p;
        EXPECT_LT(d, 6.0) << p;
      }
      // The entry and every target are clear of the obstacle (targets were
      // drawn >= 3 mm (brain) / 15 mm (skull) from the masks; in the lumen
      // >= 2.5 mm deep in the mask, the entry 3.5 mm).
      const double outer_need = 0.5 * scene.tubes.front().outer_diameter + scene.clearance;
      const double inner_need = 0.5 * scene.tubes.back().outer_diameter + scene.clearance;
      EXPECT_GT(obstacles[i].signedDistance(scene.base.p_WB), outer_need);
      for (const auto& t : scene.targets)
        EXPECT_GT(obstacles[i].signedDistance(t), inner_need) << t.transpose();
    }
    if (c.file == "skull-ct.json") {
      // The burr hole (radius 7 mm) leaves the entry axis clear through the bone.
      for (const auto& p : summary.at("skull.stl").at("burr_hole_axis"))
        EXPECT_GT(obstacles[0].signedDistance(vec(p)), 5.0) << p;
      EXPECT_GE(summary.at("skull.stl").at("triangles").get<int>(), 100000);
    }
    if (c.file.rfind("skull-ct-transnasal", 0) == 0) {
      // The nominal entry is the deepest air of the nostril: the whole disc,
      // with the outer tube around it, is clear of bone; every target is
      // clear by the outer tube's radius (not just the inner one's).
      const nlohmann::json& tn = summary.at("skull-ct-transnasal");
      const nlohmann::json& region = tn.at("region");
      const double outer_need = 0.5 * scene.tubes.front().outer_diameter + scene.clearance;
      EXPECT_GT(obstacles[0].signedDistance(scene.base.p_WB),
                region.at("radius").get<double>() + outer_need);
      for (const auto& t : scene.targets)
        EXPECT_GT(obstacles[0].signedDistance(t), outer_need) << t.transpose();
      EXPECT_GE(tn.at("nostril_air_depth_mm").get<double>(),
                region.at("radius").get<double>() + outer_need);
    }
  }
}

// Free-entry variants (CONTRACT section 7, issue 15): the fixed scene's
// robot, obstacles and targets, with a disc the entry may lie in and a cone
// around the nominal direction.
struct FreeCase {
  std::string fixed, free;
};

const std::vector<FreeCase>& freeCases() {
  static const std::vector<FreeCase> cases = {
      {"skull-ct.json", "skull-ct-free-entry.json"},
      {"brain-deep-targets.json", "brain-deep-targets-free-entry.json"},
      {"skull-ct-transnasal-fixed.json", "skull-ct-transnasal.json"},
  };
  return cases;
}

TEST(AnatomyScenes, FreeEntryVariantsMatchTheirFixedScenes) {
  for (const FreeCase& c : freeCases()) {
    SCOPED_TRACE(c.free);
    const io::Scene fixed = io::loadScene(kAnatomyDir + "/" + c.fixed);
    const io::Scene free = io::loadScene(kAnatomyDir + "/" + c.free);
    EXPECT_EQ(fixed.planner.entry, nullptr);
    ASSERT_NE(free.planner.entry, nullptr);
    EXPECT_EQ(free.targets, fixed.targets);
    EXPECT_EQ(free.base.p_WB, fixed.base.p_WB);
    EXPECT_EQ(free.base.R_WB, fixed.base.R_WB);
    ASSERT_EQ(free.obstacles.size(), fixed.obstacles.size());
    for (std::size_t i = 0; i < free.obstacles.size(); ++i)
      EXPECT_EQ(free.obstacles[i].path(), fixed.obstacles[i].path());
    const nlohmann::json start = readJson(kAnatomyDir + "/" + c.free).at("start");
    EXPECT_EQ(start.at("region").at("type"), "disc");
    EXPECT_GT(start.at("region").at("radius").get<double>(), 0.0);
    EXPECT_GT(start.at("direction_cone").get<double>(), 0.0);
  }
}

// Each variant's targets planned with the default method, and the fixed
// scene's too: every success re-validated at the pose it reports (region
// and cone checked from the scene file's numbers, not the planner's
// EntrySpace, then CONTRACT section 2 on the model moved there), and the
// free entry reaches at least as many targets as the fixed one.
TEST(AnatomyScenes, FreeEntryPlansAreValidAndReachAtLeastTheFixedTargets) {
  for (const FreeCase& c : freeCases()) {
    SCOPED_TRACE(c.free);
    io::Scene free_scene = io::loadScene(kAnatomyDir + "/" + c.free);
    const std::string missing = missingGenerated(free_scene);
    if (!missing.empty()) {
      if (std::getenv("CANNULA_REQUIRE_ANATOMY") != nullptr)
        FAIL() << missing << " is missing although CANNULA_REQUIRE_ANATOMY is set";
      GTEST_SKIP() << missing << " is missing: run assets/anatomy/build.sh";
    }
    const nlohmann::json start = readJson(kAnatomyDir + "/" + c.free).at("start");
    const nlohmann::json& region = start.at("region");
    const Eigen::Vector3d centre = vec(region.at("center"));
    const Eigen::Vector3d normal = vec(region.at("normal")).normalized();
    const double radius = region.at("radius").get<double>();
    const Eigen::Vector3d nominal_dir = vec(start.at("direction")).normalized();
    const double cone = start.at("direction_cone").get<double>() * M_PI / 180.0;

    evaluation::ProblemOptions options;
    options.field_cache = false;
    io::Scene fixed_scene = io::loadScene(kAnatomyDir + "/" + c.fixed);
    fixed_scene.planner.threads = 1;
    free_scene.planner.threads = 1;
    const evaluation::Problem fixed(std::move(fixed_scene), options);
    const evaluation::Problem free(std::move(free_scene), options);
    const planner::EntrySpace* entry = free.scene.planner.entry.get();
    ASSERT_NE(entry, nullptr);
    std::size_t fixed_ok = 0, free_ok = 0;
    for (const Eigen::Vector3d& target : free.scene.targets) {
      SCOPED_TRACE(target.transpose());
      const planner::PlanResult f = fixed.planner.plan(target);
      if (f.success()) {
        ++fixed_ok;
        planner::ValidationOptions v;
        v.tolerance = fixed.scene.planner.tolerance;
        v.clearance = fixed.scene.clearance;
        EXPECT_TRUE(planner::validate(fixed.model, fixed.obstacles, f.q, target, v).valid);
      }
      const planner::PlanResult p = free.planner.plan(target);
      if (!p.success()) continue;
      ++free_ok;
      ASSERT_TRUE(p.start_position && p.start_direction);
      const Eigen::Vector3d off = *p.start_position - centre;
      const double height = off.dot(normal);
      EXPECT_LE(std::abs(height), 1e-6);
      EXPECT_LE((off - height * normal).norm(), radius + 1e-6);
      EXPECT_NEAR(p.start_direction->norm(), 1.0, 1e-9);
      EXPECT_LE(std::acos(std::min(1.0, p.start_direction->normalized().dot(nominal_dir))),
                cone + 1e-6);
      const auto moved = planner::modelAtPlanEntry(free.model, entry, p);
      ASSERT_NE(moved, nullptr);
      EXPECT_NEAR((moved->base().p_WB - *p.start_position).norm(), 0.0, 1e-9);
      planner::ValidationOptions v;
      v.tolerance = free.scene.planner.tolerance;
      v.clearance = free.scene.clearance;
      v.entry = entry;
      const planner::ValidationReport report =
          planner::validate(*moved, free.obstacles, p.q, target, v);
      EXPECT_TRUE(report.valid) << report.reason;
      EXPECT_NEAR(report.tip_error, p.tip_error, 1e-9);
    }
    EXPECT_GE(free_ok, fixed_ok);
    EXPECT_GT(free_ok, 0u);
    std::cout << c.free << ": free entry " << free_ok << " / " << free.scene.targets.size()
              << ", fixed " << fixed_ok << "\n";
  }
}

// The brain scene's structures read as labelmaps straight from the atlases
// (brain-deep-targets-labelmap.json): same entry and targets as the mesh
// scene, and its obstacles agree with the masks the mesh scene's obstacles
// came from (the same probe points; voxel boxes stand up to half a voxel
// diagonal beyond a mask's voxel centres, so the bounds are as there).
TEST(AnatomyScenes, LabelmapBrainSceneAgreesWithTheMeshScene) {
#if !CANNULA_WITH_ITK
  GTEST_SKIP()
      << "this build has no ITK (Debian's ITK headers accept GCC and clang only): no labelmaps";
#endif
  const io::Scene mesh = io::loadScene(kAnatomyDir + "/brain-deep-targets.json");
  const io::Scene labels = io::loadScene(kAnatomyDir + "/brain-deep-targets-labelmap.json");
  ASSERT_EQ(labels.obstacles.size(), mesh.obstacles.size());
  EXPECT_EQ(labels.targets, mesh.targets);
  EXPECT_EQ(labels.base.p_WB, mesh.base.p_WB);
  EXPECT_EQ(labels.base.R_WB, mesh.base.R_WB);
  for (std::size_t i = 0; i < labels.obstacles.size(); ++i) {
    EXPECT_EQ(labels.obstacles[i].kind, geometry::ObstacleKind::kLabelmap);
    EXPECT_EQ(labels.obstacles[i].name, mesh.obstacles[i].name);
    EXPECT_TRUE(labels.obstacles[i].file()->ras);
  }
  std::string missing = missingGenerated(mesh);
  for (const auto& spec : labels.obstacles)
    if (missing.empty() && !fs::exists(spec.path())) missing = spec.path();
  if (!missing.empty()) {
    if (std::getenv("CANNULA_REQUIRE_ANATOMY") != nullptr)
      FAIL() << missing << " is missing although CANNULA_REQUIRE_ANATOMY is set";
    GTEST_SKIP() << missing << " is missing: run assets/anatomy/build.sh";
  }
  const nlohmann::json summary = readSummary();
  const geometry::ObstacleSet obstacles = geometry::loadObstacles(labels.obstacles);
  for (std::size_t i = 0; i < obstacles.size(); ++i) {
    const std::string key = fs::path(mesh.obstacles[i].path()).filename().string();
    SCOPED_TRACE(key);
    const nlohmann::json& probes = summary.at(key).at("probes");
    for (const auto& p : probes.at("inside"))
      EXPECT_LT(obstacles[i].signedDistance(vec(p)), -0.5) << p;
    for (const auto& p : probes.at("outside")) {
      const double d = obstacles[i].signedDistance(vec(p));
      EXPECT_GT(d, 0.75) << p;
      EXPECT_LT(d, 6.0) << p;
    }
    const double outer_need = 0.5 * labels.tubes.front().outer_diameter + labels.clearance;
    const double inner_need = 0.5 * labels.tubes.back().outer_diameter + labels.clearance;
    EXPECT_GT(obstacles[i].signedDistance(labels.base.p_WB), outer_need);
    for (const auto& t : labels.targets)
      EXPECT_GT(obstacles[i].signedDistance(t), inner_need) << t.transpose();
  }
}

}  // namespace
}  // namespace cannula
