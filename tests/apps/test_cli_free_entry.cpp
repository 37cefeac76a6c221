// `cannula plan` with a free entry (CONTRACT section 7) and a file-backed
// obstacle: the wall scene with its wall as a point cloud. The plan says the
// pose it used in `start`; the tip recomputed from that pose and the tubes
// by section 1's kinematics (here, independently of the library) is the
// plan's tip, within tolerance of the target. The nominal pose would not
// give it: a checker must read the plan's `start`.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_util.h"

namespace {

using nlohmann::json;

const std::string kWall = std::string(CANNULA_ASSETS_DIR) + "/free_entry/wall.json";

Eigen::Vector3d vec(const json& j) {
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

// CONTRACT section 1: the tip of the circular-arc robot for `plan`'s tubes
// at the pose (position, direction) with the scene's reference.
Eigen::Vector3d contractTip(const json& scene, const json& plan, const Eigen::Vector3d& p_WB,
                            const Eigen::Vector3d& direction) {
  const Eigen::Vector3d z = direction.normalized();
  const Eigen::Vector3d ref = vec(scene["start"]["reference"]);
  const Eigen::Vector3d x = (ref - ref.dot(z) * z).normalized();
  Eigen::Matrix3d R;
  R << x, z.cross(x), z;
  Eigen::Vector3d p = p_WB;
  double previous = 0.0;
  for (std::size_t i = 0; i < plan["tubes"].size(); ++i) {
    const json& tube = scene["robot"]["tubes"][i];
    const double l = plan["tubes"][i]["length"].get<double>();
    const double theta = plan["tubes"][i]["rotation"].get<double>();
    const double k = tube.contains("radius_of_curvature")
                         ? 1.0 / tube["radius_of_curvature"].get<double>()
                         : 0.0;
    R = R * Eigen::AngleAxisd(theta - previous, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    previous = theta;
    if (k == 0.0) {
      p += R * Eigen::Vector3d(0, 0, l);
    } else {
      p += R * Eigen::Vector3d((1 - std::cos(k * l)) / k, 0, std::sin(k * l) / k);
      R = R * Eigen::AngleAxisd(k * l, Eigen::Vector3d::UnitY()).toRotationMatrix();
    }
  }
  return p;
}

TEST(CliFreeEntry, PointCloudWallPlansAtTheStartItReports) {
  cannula::test::TempDir dir;
  std::ostringstream cloud;  // balls of 2 mm on a 2 mm grid in z = 20, x up to 12
  for (int x = -14; x <= 10; x += 2)
    for (int y = -14; y <= 14; y += 2) cloud << x << " " << y << " 20\n";
  dir.write("wall.xyz", cloud.str());
  json scene = json::parse(cannula::test::readText(kWall));
  scene["obstacles"] = {{{"type", "points"}, {"file", "wall.xyz"}, {"radius", 2.0}}};
  const std::string free_scene = dir.write("free.json", scene.dump());
  json fixed = scene;
  fixed["start"].erase("region");
  fixed["start"].erase("direction_cone");
  const std::string fixed_scene = dir.write("fixed.json", fixed.dump());

  const cannula::test::CliOutcome f = cannula::test::runCannula(
      "plan " + fixed_scene + " --target=15,0,40 -o " + dir.file("fixed-plan.json") + " --quiet");
  EXPECT_EQ(f.code, 3) << f.err;
  const json fp = json::parse(cannula::test::readText(dir.file("fixed-plan.json")));
  EXPECT_EQ(fp["status"], "failed");
  EXPECT_FALSE(fp.contains("start"));

  const cannula::test::CliOutcome r = cannula::test::runCannula(
      "plan " + free_scene + " --target=15,0,40 -o " + dir.file("plan.json") + " --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  const json plan = json::parse(cannula::test::readText(dir.file("plan.json")));
  ASSERT_EQ(plan["status"], "success");
  ASSERT_TRUE(plan.contains("start"));
  const Eigen::Vector3d p = vec(plan["start"]["position"]), d = vec(plan["start"]["direction"]);
  // In the disc (centre 0, normal z, radius 20) and the 10 degree cone about z.
  EXPECT_NEAR(p.z(), 0.0, 1e-9);
  EXPECT_LE(std::hypot(p.x(), p.y()), 20.0 + 1e-9);
  EXPECT_LE(std::acos(d.normalized().z()), 10.0 * M_PI / 180.0 + 1e-9);
  EXPECT_GT(plan["min_clearance"].get<double>(), 0.0);
  const Eigen::Vector3d tip = contractTip(scene, plan, p, d);
  EXPECT_NEAR((tip - vec(plan["tip"])).norm(), 0.0, 1e-6);
  EXPECT_LE((tip - Eigen::Vector3d(15, 0, 40)).norm(), 0.5 + 1e-9);
  // From the nominal pose the same tubes end elsewhere.
  const Eigen::Vector3d nominal =
      contractTip(scene, plan, vec(scene["start"]["position"]), vec(scene["start"]["direction"]));
  EXPECT_GT((nominal - Eigen::Vector3d(15, 0, 40)).norm(), 1.0);
}

}  // namespace
