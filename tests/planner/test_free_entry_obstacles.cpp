// A free entry (CONTRACT section 7, issue 15) with every obstacle type and
// with the cosserat model: the wall scene's situation, where only an entry
// moved in the region reaches the target, built with the wall as a
// tetrahedral mesh, an OctoMap, a label volume and a point cloud, and as a
// lumen (free_inside) the nominal entry cannot leave towards the target.
// Each: the fixed entry fails; the free entry succeeds, at a pose in region
// and cone, valid against the exact obstacles at that pose.
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cannula/core/error.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/tetmesh_file.h"
#include "free_entry_test_util.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::planner {
namespace {

using nlohmann::json;
using Vec3 = Eigen::Vector3d;

// The wall of wall.json's spheres as a box (mm): the spheres' extent in x
// and y, 4 mm thick about z = 20. The region's entries beyond x = 11 pass it.
const Vec3 kWallLo(-15, -15, 18), kWallHi(11, 15, 22);

// Each obstacle type's wall, written into `dir`: the scene's obstacle entry.
json tetmeshWall(const test::TempDir& dir) {
  const geometry::TriangleMesh box = test::boxMesh(kWallLo, kWallHi);
  test::writeMsh(dir.file("wall.msh"), test::coneTetrahedra(box, 0.5 * (kWallLo + kWallHi)), "2.2");
  return {{"type", "tetmesh"}, {"file", "wall.msh"}, {"name", "wall"}};
}

// 1 mm cells (file in m, so 0.001): the voxels exactly fill the box, whose
// faces lie on the grid's cell boundaries.
json octomapWall(const test::TempDir& dir) {
  octomap::OcTree tree(0.001);
  for (double x = kWallLo.x() + 0.5; x < kWallHi.x(); x += 1.0)
    for (double y = kWallLo.y() + 0.5; y < kWallHi.y(); y += 1.0)
      for (double z = kWallLo.z() + 0.5; z < kWallHi.z(); z += 1.0)
        tree.updateNode(octomap::point3d(static_cast<float>(x / 1000), static_cast<float>(y / 1000),
                                         static_cast<float>(z / 1000)),
                        true, true);
  tree.updateInnerOccupancy();
  tree.toMaxLikelihood();
  tree.prune();
  EXPECT_TRUE(tree.writeBinary(dir.file("wall.bt")));
  return {{"type", "octomap"}, {"file", "wall.bt"}, {"units", "m"}, {"name", "wall"}};
}

// A MetaImage of 1 mm voxels, label 1 in the box and 0 in a one-voxel
// border around it (written by hand: the data follows the header).
json labelmapWall(const test::TempDir& dir) {
  const Eigen::Vector3i size = (kWallHi - kWallLo).cast<int>() + Eigen::Vector3i::Constant(2);
  const Vec3 origin = kWallLo - Vec3::Constant(0.5);  // the first voxel's centre
  std::ostringstream out;
  out << "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n"
      << "CompressedData = False\nTransformMatrix = 1 0 0 0 1 0 0 0 1\n"
      << "Offset = " << origin.x() << " " << origin.y() << " " << origin.z() << "\n"
      << "ElementSpacing = 1 1 1\nDimSize = " << size.x() << " " << size.y() << " " << size.z()
      << "\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
  for (int z = 0; z < size.z(); ++z)
    for (int y = 0; y < size.y(); ++y)
      for (int x = 0; x < size.x(); ++x) {
        const bool border = x == 0 || y == 0 || z == 0 || x == size.x() - 1 || y == size.y() - 1 ||
                            z == size.z() - 1;
        out << static_cast<char>(border ? 0 : 1);
      }
  dir.write("wall.mha", out.str());
  return {
      {"type", "labelmap"}, {"file", "wall.mha"}, {"labels", json::array({1})}, {"name", "wall"}};
}

// Balls of radius 2 mm on a 2 mm grid in z = 20: a wall 4 mm thick at the
// balls' centres, at least 2.8 mm between them; x up to 12 mm.
json pointCloudWall(const test::TempDir& dir) {
  std::ostringstream out;
  for (int x = -14; x <= 10; x += 2)
    for (int y = -14; y <= 14; y += 2) out << x << " " << y << " 20\n";
  dir.write("wall.xyz", out.str());
  return {{"type", "points"}, {"file", "wall.xyz"}, {"radius", 2.0}, {"name", "wall"}};
}

// A lumen of 5 mm cubes: a chamber x in [-10, 20], |y| <= 5, z in [-5, 5]
// around the nominal entry and a chimney x in [10, 20] up to z = 50 over
// the target. From the nominal entry the cannula leaves the chamber's
// ceiling before it is over the chimney; an entry under the chimney goes
// straight up.
json lumenCubes(const test::TempDir& dir, bool chamber) {
  std::vector<Eigen::Vector3i> cells;
  for (int x = -2; x <= 3; ++x)
    for (int y = -1; y <= 0; ++y)
      for (int z = -1; z <= 9; ++z)
        if ((chamber && z <= 0) || x >= 2) cells.push_back({x, y, z});
  const geometry::TriangleMesh surface =
      geometry::tetMeshBoundary(test::cubeCellsTetrahedra(cells, 5.0));
  test::writeStl(dir.file("lumen.stl"), surface, true);
  return {{"type", "mesh"}, {"file", "lumen.stl"}, {"free_inside", true}, {"name", "lumen"}};
}

json lumen(const test::TempDir& dir) { return lumenCubes(dir, true); }

struct ObstacleCase {
  const char* name;
  std::function<json(const test::TempDir&)> write;
  bool is_the_box;  ///< the obstacle is exactly the box [kWallLo, kWallHi]
  // An entry 0.1 mm inside the obstacle (outside the lumen) whose straight
  // shaft along `leaving` is clear from 0.1 mm on, for `length` mm.
  Vec3 inside;
  Vec3 leaving;
  double length;
};

// ctest's names show the case, not its bytes.
void PrintTo(const ObstacleCase& c, std::ostream* out) { *out << c.name; }

std::string caseName(const ::testing::TestParamInfo<ObstacleCase>& info) { return info.param.name; }

// 0.1 mm under the wall's top face (and the top of the ball at (0, 0, 20)).
const Vec3 kTop(0, 0, 21.9), kUp(0, 0, 1);

class FreeEntryObstacles : public ::testing::TestWithParam<ObstacleCase> {
 protected:
  void SetUp() override {
#if !CANNULA_WITH_ITK
    if (std::string(GetParam().name) == "Labelmap") GTEST_SKIP() << "a build without ITK";
#endif
  }
};

TEST_P(FreeEntryObstacles, FixedEntryFailsFreeEntrySucceeds) {
  const auto t0 = std::chrono::steady_clock::now();
  test::TempDir dir;
  json j = json::parse(test::readText(test::kFreeEntryWall));
  j["obstacles"] = {GetParam().write(dir)};
  const auto free = test::loadForMethod(dir.write("free.json", j.dump()), Method::kSqp);
  j["start"].erase("region");
  j["start"].erase("direction_cone");
  const auto fixed = test::loadForMethod(dir.write("fixed.json", j.dump()), Method::kSqp);
  ASSERT_EQ(fixed->scene.planner.entry, nullptr);
  ASSERT_EQ(free->obstacles.size(), 1u);

  const PlanResult f = fixed->planner.plan(*fixed->scene.target);
  EXPECT_FALSE(f.success()) << "the nominal entry reached the target";
  const PlanResult p = free->planner.plan(*free->scene.target);
  ASSERT_TRUE(p.success()) << p.reason;
  test::expectValidAtItsPose(*free, p);
  EXPECT_GT((*p.start_position - free->scene.base.p_WB).norm(), 1.0);
  if (GetParam().is_the_box) {  // and against the box itself, independently of the file
    const geometry::ObstacleSet box(
        {std::make_shared<geometry::MeshObstacle>(test::boxMesh(kWallLo, kWallHi))});
    test::expectValidAtItsPose(*free, p, &box);
  }
  std::printf("%s: entry (%.2f, %.2f, %.2f), %d restarts, %.2f s\n", GetParam().name,
              p.start_position->x(), p.start_position->y(), p.start_position->z(), p.restarts,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
}

// The entry point's own clearance counts for every obstacle type: a shaft
// whose first 0.1 mm lies in the obstacle (outside the lumen) is invalid,
// the same shaft started 0.2 mm further along valid. Validated at the pose
// the planner would use (withBase), as free entry does.
TEST_P(FreeEntryObstacles, AnEntryInsideTheObstacleIsInvalid) {
  test::TempDir dir;
  json j = json::parse(test::readText(test::kFreeEntryWall));
  j["obstacles"] = {GetParam().write(dir)};
  const auto problem = test::loadForMethod(dir.write("scene.json", j.dump()), Method::kSqp);
  const ObstacleCase& c = GetParam();
  ValidationOptions v;
  v.tolerance = problem->scene.planner.tolerance;
  for (const bool inside : {true, false}) {
    const Vec3 p = inside ? c.inside : Vec3(c.inside + 0.2 * c.leaving);
    const double length = inside ? c.length : c.length - 0.2;
    const auto model =
        problem->model.withBase(kinematics::BasePose::fromDirection(p, c.leaving, nullptr));
    Eigen::VectorXd q(4);
    q << length, 0.0, 0.0, 0.0;
    const ValidationReport r =
        validate(*model, problem->obstacles, q, Vec3(p + length * c.leaving), v);
    EXPECT_TRUE(r.tip_ok) << c.name;
    EXPECT_EQ(r.valid, !inside) << c.name << (inside ? " inside: " : " outside: ") << r.reason;
    EXPECT_EQ(r.clearance_ok, !inside) << c.name;
    EXPECT_NEAR(r.min_clearance, inside ? -0.1 : 0.1, 0.02) << c.name << " at " << p.transpose();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Types, FreeEntryObstacles,
    ::testing::Values(ObstacleCase{"TetMesh", tetmeshWall, true, kTop, kUp, 10},
                      ObstacleCase{"Octomap", octomapWall, true, kTop, kUp, 10},
                      ObstacleCase{"Labelmap", labelmapWall, true, kTop, kUp, 10},
                      ObstacleCase{"PointCloud", pointCloudWall, false, kTop, kUp, 10},
                      ObstacleCase{"Lumen", lumen, false, Vec3(0, 0, 5.1), -kUp, 9.8}),
    caseName);

// A lumen the nominal entry lies outside of, the chimney alone: the scene
// is refused for a fixed entry (the check for a lumen given the wrong way
// round), but a free entry whose region reaches into the lumen is a
// planning problem, and plans from inside it. A region wholly outside the
// lumen is still refused, naming start.region.
TEST(FreeEntryLumen, TheNominalEntryMayLieOutsideWhenTheRegionReachesIn) {
  test::TempDir dir;
  json j = json::parse(test::readText(test::kFreeEntryWall));
  j["obstacles"] = {lumenCubes(dir, false)};
  const auto error = [&](const json& scene, const std::string& name) -> std::string {
    try {
      test::loadForMethod(dir.write(name, scene.dump()), Method::kSqp);
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_EQ(error(j, "free.json"), "");
  const auto free = test::loadForMethod(dir.file("free.json"), Method::kSqp);
  const PlanResult p = free->planner.plan(*free->scene.target);
  ASSERT_TRUE(p.success()) << p.reason;
  test::expectValidAtItsPose(*free, p);
  EXPECT_GT(free->obstacles[0].signedDistance(*p.start_position), 0.0);

  json fixed = j;
  fixed["start"].erase("region");
  fixed["start"].erase("direction_cone");
  const std::string f = error(fixed, "fixed.json");
  EXPECT_NE(f.find("start.position"), std::string::npos) << f;
  EXPECT_NE(f.find("not inside the lumen"), std::string::npos) << f;

  json outside = j;  // a disc of 5 mm about the nominal entry: 5 mm short of the lumen
  outside["start"]["region"]["radius"] = 5.0;
  const std::string o = error(outside, "outside.json");
  EXPECT_NE(o.find("not inside the lumen"), std::string::npos) << o;
  EXPECT_NE(o.find("start.region"), std::string::npos) << o;
}

// The wall scene with a cosserat robot (torsionally compliant tubes, mm,
// Pa): a straight outer tube and a precurved inner one. The fixed entry
// fails; the free entry's plan is valid at its pose on the cosserat
// backbone. Few restarts and a time limit: each backbone is an ODE solve.
json cosseratWall() {
  json j = json::parse(test::readText(test::kFreeEntryWall));
  j["robot"] = {{"model", "cosserat"},
                {"tubes",
                 {{{"name", "outer"},
                   {"length", 60.0},
                   {"outer_diameter", 1.2},
                   {"inner_diameter", 1.0},
                   {"youngs_modulus", 6e10}},
                  {{"name", "inner"},
                   {"length", 100.0},
                   {"curved_length", 40.0},
                   {"radius_of_curvature", 40.0},
                   {"outer_diameter", 0.8},
                   {"inner_diameter", 0.6},
                   {"youngs_modulus", 6e10}}}}};
  j["planner"]["restarts"] = 4;
  j["planner"]["max_restarts"] = 4;  // the fixed entry: no more restarts after 4 failures
  j["planner"]["time_limit"] = 20.0;
  return j;
}

TEST(FreeEntryCosserat, FixedEntryFailsFreeEntrySucceeds) {
  test::TempDir dir;
  json j = cosseratWall();
  const auto free = test::loadForMethod(dir.write("free.json", j.dump()), Method::kSqp);
  ASSERT_STREQ(free->model.name(), "cosserat");
  j["start"].erase("region");
  j["start"].erase("direction_cone");
  const auto fixed = test::loadForMethod(dir.write("fixed.json", j.dump()), Method::kSqp);
  const auto t0 = std::chrono::steady_clock::now();
  const PlanResult f = fixed->planner.plan(*fixed->scene.target);
  EXPECT_FALSE(f.success());
  std::printf("fixed: %d restarts, %s\n", f.restarts, f.reason.c_str());
  const auto t1 = std::chrono::steady_clock::now();
  const PlanResult p = free->planner.plan(*free->scene.target);
  const auto t2 = std::chrono::steady_clock::now();
  std::printf("cosserat: fixed %.2f s, free %.2f s (%d restarts)\n",
              std::chrono::duration<double>(t1 - t0).count(),
              std::chrono::duration<double>(t2 - t1).count(), p.restarts);
  ASSERT_TRUE(p.success()) << p.reason;
  test::expectValidAtItsPose(*free, p);
  EXPECT_STREQ(modelAtPlanEntry(free->model, free->scene.planner.entry.get(), p)->name(),
               "cosserat");
}

}  // namespace
}  // namespace cannula::planner
