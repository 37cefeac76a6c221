// The steps of renderFigure on their own (src/visual/figure_steps.h): what is
// drawn, each view's extent, the one scale, the projection into a panel, the
// header's numbers, the scale bar's length and a silhouette.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <memory>

#include "cannula/geometry/point_cloud.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/sphere_mesh.h"
#include "cannula/visual/cloud_sample.h"
#include "visual/figure_steps.h"
#include "visual/visual_test_util.h"

namespace cannula::visual::detail {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// An obstacle with bounds but no surface (like an octree), or no finite bounds at all.
class BoundsOnly final : public geometry::Obstacle {
 public:
  explicit BoundsOnly(geometry::Aabb box) : box_(box) { setName("bounds"); }
  double signedDistance(const Eigen::Vector3d& p) const override { return p.norm(); }
  geometry::Aabb bounds() const override { return box_; }
  geometry::ObstacleKind kind() const override { return geometry::ObstacleKind::kOctomap; }

 private:
  geometry::Aabb box_;
};

TEST(FigureSteps, ViewsAreOrthonormalRightHandedFrames) {
  const auto views = figureViews();
  ASSERT_EQ(views.size(), 4u);
  EXPECT_EQ(views[0].id, "top");
  EXPECT_EQ(views[3].id, "oblique");
  for (const ViewDef& v : views) {
    EXPECT_NEAR(v.u.norm(), 1.0, 1e-12) << v.id;
    EXPECT_NEAR(v.v.norm(), 1.0, 1e-12) << v.id;
    EXPECT_NEAR((v.u.cross(v.v) - v.w).norm(), 0.0, 1e-12) << v.id;  // w toward the viewer
  }
}

TEST(FigureSteps, DrawnObstaclesAreSpheresMeshesOrFiniteBoxes) {
  const geometry::ObstacleSet set(
      {std::make_shared<geometry::Sphere>(Eigen::Vector3d(1, 2, 3), 0.5),
       std::make_shared<test::SurfaceObstacle>(geometry::sphereMesh({5, 5, 5}, 1.0, 4), "blob"),
       std::make_shared<BoundsOnly>(
           geometry::Aabb{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(2, 4, 6)}),
       std::make_shared<BoundsOnly>(
           geometry::Aabb{Eigen::Vector3d::Constant(-kInf), Eigen::Vector3d::Constant(kInf)})});
  const auto drawn = drawnObstacles(set);
  ASSERT_EQ(drawn.size(), 3u);  // the unbounded one is left out
  EXPECT_EQ(drawn[0].kind, "sphere");
  EXPECT_NEAR((drawn[0].centre - Eigen::Vector3d(1, 2, 3)).norm(), 0.0, 0.0);
  EXPECT_EQ(drawn[1].kind, "mesh");
  EXPECT_EQ(drawn[1].name, "blob");
  EXPECT_EQ(drawn[1].mesh.triangles.size(), 48u);
  EXPECT_EQ(drawn[2].kind, "box");
  ASSERT_EQ(drawn[2].mesh.vertices.size(), 8u);
  EXPECT_NEAR((drawn[2].mesh.vertices[7] - Eigen::Vector3d(2, 4, 6)).norm(), 0.0, 0.0);
  EXPECT_NEAR((drawn[2].centre - Eigen::Vector3d(1, 2, 3)).norm(), 0.0, 0.0);
  EXPECT_TRUE(test::closedAndConsistent(drawn[2].mesh));
}

TEST(FigureSteps, CloudSampleIsAllOrAnEvenStride) {
  EXPECT_EQ(cloudSample(3, 5), (std::vector<std::size_t>{0, 1, 2}));
  EXPECT_EQ(cloudSample(5, 5), (std::vector<std::size_t>{0, 1, 2, 3, 4}));
  EXPECT_EQ(cloudSample(10, 4), (std::vector<std::size_t>{0, 2, 5, 7}));
  EXPECT_TRUE(cloudSample(10, 0).empty());
  const auto big = cloudSample(1000000, 2000);
  ASSERT_EQ(big.size(), 2000u);
  EXPECT_EQ(big[1], 500u);
  EXPECT_EQ(big.back(), 999500u);
}

TEST(FigureSteps, PointCloudIsDrawnAsItsPointsWithinTheBudget) {
  std::vector<Eigen::Vector3d> points;
  for (int k = 0; k < 10; ++k) points.emplace_back(k, 0, 0);
  auto cloud = std::make_shared<geometry::PointCloudObstacle>(points, 0.25);
  cloud->setName("scan");
  const geometry::ObstacleSet set({cloud});
  const auto all = drawnObstacles(set);
  ASSERT_EQ(all.size(), 1u);
  EXPECT_EQ(all[0].kind, "points");
  EXPECT_EQ(all[0].name, "scan");
  EXPECT_TRUE(all[0].mesh.triangles.empty());  // not its box
  EXPECT_EQ(all[0].points.size(), 10u);
  EXPECT_EQ(all[0].total_points, 10u);
  EXPECT_EQ(all[0].radius, 0.25);
  EXPECT_NEAR((all[0].centre - Eigen::Vector3d(4.5, 0, 0)).norm(), 0.0, 1e-12);
  const auto few = drawnObstacles(set, 4);
  ASSERT_EQ(few[0].points.size(), 4u);
  EXPECT_EQ(few[0].total_points, 10u);
  EXPECT_EQ(few[0].points[1], points[2]);
  EXPECT_EQ(few[0].points[3], points[7]);
  // The extent holds every point, drawn or not, grown by the radius.
  FigureContent content;
  content.obstacles = few;
  const Extent e = viewExtent(figureViews()[0], content);
  EXPECT_NEAR(e.u0, -0.25, 1e-12);
  EXPECT_NEAR(e.u1, 9.25, 1e-12);
  EXPECT_NEAR(e.v1, 0.25, 1e-12);
}

TEST(FigureSteps, DiscsPathIsOneCircleAPoint) {
  const auto project = [](const Eigen::Vector3d& p) { return Eigen::Vector2d(10 * p.x(), 5); };
  EXPECT_EQ(discsPath({{1, 0, 0}, {2, 0, 0}}, project, 1.5),
            "M8.5 5.0a1.50 1.50 0 1 0 3.00 0a1.50 1.50 0 1 0 -3.00 0"
            "M18.5 5.0a1.50 1.50 0 1 0 3.00 0a1.50 1.50 0 1 0 -3.00 0");
  EXPECT_EQ(discsPath({}, project, 1.5), "");
}

TEST(FigureSteps, ExtentHoldsStartTargetToleranceTubesAndSphereRadii) {
  FigureContent c;
  c.start = Eigen::Vector3d(0, 0, 0);
  c.target = Eigen::Vector3d(10, 0, 0);
  c.tolerance = 1.0;
  c.tube_points = {{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(4, -3, 9)},
                   {Eigen::Vector3d(kInf, 0, 0)}};  // skipped: not finite
  const geometry::Sphere sphere(Eigen::Vector3d(5, 5, 5), 2.0);
  DrawnObstacle s;
  s.sphere = &sphere;
  c.obstacles.push_back(s);
  const auto views = figureViews();
  const Extent top = viewExtent(views[0], c);  // u = x, v = y
  EXPECT_NEAR(top.u0, 0.0, 0.0);
  EXPECT_NEAR(top.u1, 11.0, 0.0);
  EXPECT_NEAR(top.v0, -3.0, 0.0);
  EXPECT_NEAR(top.v1, 7.0, 0.0);
  const Extent front = viewExtent(views[1], c);  // u = x, v = z
  EXPECT_NEAR(front.v0, -1.0, 0.0);
  EXPECT_NEAR(front.v1, 9.0, 0.0);
}

TEST(FigureSteps, CommonScaleFitsTheLargestExtentInsideThePadding) {
  Extent a, b;
  a.add(0, 0), a.add(10, 5);  // 10 x 5
  b.add(0, 0), b.add(2, 20);  // 2 x 20
  // Drawing area 460 - 68 = 392 wide, 400 - 78 = 322 high.
  EXPECT_NEAR(commonScale({a, b}, 460, 400), std::min(392.0 / 10.0, 322.0 / 20.0), 1e-12);
  EXPECT_NEAR(commonScale({a}, 460, 400), std::min(392.0 / 10.0, 322.0 / 5.0), 1e-12);
  EXPECT_NEAR(commonScale({a}, 10, 10), 1.0, 0.0);  // no room: a negative scale falls back to 1
}

TEST(FigureSteps, PanelProjectionCentresTheExtentWithVUp) {
  const auto views = figureViews();
  Extent e;
  e.add(2, 4), e.add(6, 8);  // centre (4, 6)
  const Panel p = panelAt(3, views[0], e, 10.0, 460, 400);
  EXPECT_NEAR(p.x0, 16 + 460 + 16, 0.0);  // second column
  EXPECT_NEAR(p.y0, 64 + 400 + 16, 0.0);  // second row
  const Eigen::Vector2d c = p.project(Eigen::Vector3d(4, 6, 99));
  EXPECT_NEAR(c.x(), p.x0 + 230, 1e-12);
  EXPECT_NEAR(c.y(), p.y0 + 205, 1e-12);  // 5 px below the middle, under the title
  const Eigen::Vector2d up = p.project(Eigen::Vector3d(5, 7, 0));
  EXPECT_NEAR(up.x() - c.x(), 10.0, 1e-12);
  EXPECT_NEAR(up.y() - c.y(), -10.0, 1e-12);
  // An extent without a finite centre projects about the origin.
  Extent none;
  none.u0 = -kInf, none.u1 = kInf, none.v0 = -kInf, none.v1 = kInf;
  const Panel q = panelAt(0, views[0], none, 1.0, 460, 400);
  EXPECT_NEAR(q.cu, 0.0, 0.0);
  EXPECT_NEAR((q.project(Eigen::Vector3d::Zero()) - Eigen::Vector2d(q.mx, q.my)).norm(), 0.0, 0.0);
}

TEST(FigureSteps, HeaderNumbers) {
  planner::PlanResult plan;
  plan.time_s = 0.312;
  plan.method = planner::Method::kPaper;
  EXPECT_EQ(headerNumbers(plan, "cm", 0.3),
            "no configuration  \xC2\xB7  time 0.312 s  \xC2\xB7  method paper");
  plan.q = Eigen::VectorXd::Zero(2);
  plan.tip_error = 0.0123;
  plan.min_clearance = kInf;
  plan.cost = 1.15057;
  EXPECT_EQ(headerNumbers(plan, "mm", 0.3),
            "tip error 0.0123 mm (tolerance 0.3 mm)  \xC2\xB7  min clearance none (no obstacles)  "
            "\xC2\xB7  "
            "cost 1.1506  \xC2\xB7  time 0.312 s  \xC2\xB7  method paper");
  plan.min_clearance = 0.4918;
  plan.closest_obstacle = "nerve";
  plan.tip_error = NAN;
  plan.method.reset();
  EXPECT_EQ(
      headerNumbers(plan, "cm", 0.3),
      "tip error n/a cm (tolerance 0.3 cm)  \xC2\xB7  min clearance 0.4918 cm (nerve)  \xC2\xB7  "
      "cost 1.1506  \xC2\xB7  time 0.312 s");
}

TEST(FigureSteps, NiceLengthIsOneTwoOrFiveTimesAPowerOfTen) {
  EXPECT_NEAR(niceLength(0.73), 0.5, 1e-15);
  EXPECT_NEAR(niceLength(7.0), 5.0, 1e-15);
  EXPECT_NEAR(niceLength(2.0), 2.0, 1e-15);
  EXPECT_NEAR(niceLength(19.0), 10.0, 1e-15);
  EXPECT_NEAR(niceLength(0.0), 1.0, 0.0);
  EXPECT_NEAR(niceLength(kInf), 1.0, 0.0);
  EXPECT_NEAR(niceLength(NAN), 1.0, 0.0);
}

TEST(FigureSteps, SilhouetteIsRunsOfCoveredCells) {
  // A 4 x 4 px square in a 4 x 4 px panel, 2 px cells: two rows of one run each.
  geometry::TriangleMesh square;
  square.vertices = {{0, 0, 0}, {4, 0, 0}, {4, 4, 0}, {0, 4, 0}};
  square.triangles = {{0, 1, 2}, {0, 2, 3}};
  const auto identity = [](const Eigen::Vector3d& p) { return Eigen::Vector2d(p.x(), p.y()); };
  EXPECT_EQ(silhouettePath(square, identity, 0, 0, 4, 4, 2),
            "M0.0 0.0h4.0v2.0h-4.0zM0.0 2.0h4.0v2.0h-4.0z");
  // Outside the panel: nothing.
  const auto away = [](const Eigen::Vector3d& p) { return Eigen::Vector2d(p.x() + 100, p.y()); };
  EXPECT_EQ(silhouettePath(square, away, 0, 0, 4, 4, 2), "");
}

}  // namespace
}  // namespace cannula::visual::detail
