// The steps of renderFigure (figure.cpp), private to the visual library and
// declared here so tests/visual can check each one on its own: what is drawn,
// how far each view reaches, the one scale, where a point lands in a panel,
// the header's numbers, the scale bar's length and a mesh's silhouette.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "cannula/geometry/obstacle_set.h"
#include "cannula/geometry/point_cloud.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/triangle_mesh.h"
#include "cannula/kinematics/backbone.h"
#include "cannula/planner/plan_result.h"
#include "cannula/visual/plan_view.h"

namespace cannula::visual::detail {

/// One of the four views: its screen axes in world coordinates.
struct ViewDef {
  std::string id, title, u_label, v_label;
  Eigen::Vector3d u, v, w;  // screen right, screen up, toward the viewer
  bool oblique = false;
};

/// "top", "front", "side", "oblique", in panel order (row by row).
std::vector<ViewDef> figureViews();

/// One obstacle as drawn: a sphere (exact circle), a triangle surface or a
/// point cloud (a disc of the ball radius per drawn point).
struct DrawnObstacle {
  std::string name;
  const geometry::Sphere* sphere = nullptr;
  geometry::TriangleMesh mesh;
  std::string kind;  // "sphere", "mesh", "points", "box"
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  /// Its index in drawnObstacles' list (the colour of a mesh or point cloud).
  std::size_t index = 0;
  /// A point cloud: the points drawn (all of them, or cloudSample's subsample
  /// when there are more than the budget), the ball radius and the cloud's
  /// point count.
  const geometry::PointCloudObstacle* cloud = nullptr;
  std::vector<Eigen::Vector3d> points;
  double radius = 0.0;
  std::size_t total_points = 0;
};

/// Every obstacle that can be drawn: spheres as spheres; point clouds as
/// their points (at most `max_cloud_points` of each, see cloudSample); others
/// as their boundary mesh, else as their bounding box (12 triangles, the
/// corners in bit order x, y, z) when it is finite; the rest are left out.
std::vector<DrawnObstacle> drawnObstacles(const geometry::ObstacleSet& obstacles,
                                          std::size_t max_cloud_points = 2000);

/// Points along an arc, at most 2 degrees of bending apart (both ends included).
std::vector<Eigen::Vector3d> arcPoints(const kinematics::Arc& arc);

/// What the views show, gathered once (world frame, scene units).
struct FigureContent {
  Eigen::Vector3d start = Eigen::Vector3d::Zero();
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  double tolerance = 0.0;
  std::vector<std::vector<Eigen::Vector3d>> tube_points;  ///< arcPoints per tube
  std::vector<DrawnObstacle> obstacles;
};
FigureContent figureContent(const PlanView& view, std::size_t max_cloud_points = 2000);

/// The bounds of a view's content in its screen axes (u right, v up; scene
/// units), grown by the radius of a sphere or of the target's tolerance; a
/// point cloud counts with all its points (drawn or not) grown by its radius.
/// Non-finite points are skipped; empty: u0 > u1.
struct Extent {
  double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300;
  void add(double u, double v, double r = 0.0);
};
Extent viewExtent(const ViewDef& view, const FigureContent& content);

/// Pixels per scene unit: the largest at which every extent fits its panel
/// (inside the padding, below the title; an extent is at least 1e-12 wide and
/// high); 1 when that is not finite and positive.
double commonScale(const std::vector<Extent>& extents, double panel_width, double panel_height);

/// Panel `index` of the 2 x 2 grid and the projection into it: the extent's
/// centre maps to the drawing's centre, v grows upwards on screen.
struct Panel {
  double x0 = 0.0, y0 = 0.0;  ///< top left corner (SVG pixels)
  double scale = 1.0;         ///< pixels per scene unit
  Eigen::Vector3d u = Eigen::Vector3d::UnitX(), v = Eigen::Vector3d::UnitY();
  double cu = 0.0, cv = 0.0;  ///< extent centre (0 where not finite)
  double mx = 0.0, my = 0.0;  ///< drawing centre (SVG pixels)
  Eigen::Vector2d project(const Eigen::Vector3d& p_W) const;
};
Panel panelAt(std::size_t index, const ViewDef& view, const Extent& extent, double scale,
              double panel_width, double panel_height);

/// The header's second line: tip error, tolerance, clearance, cost, time and
/// method (unescaped).
std::string headerNumbers(const planner::PlanResult& plan, const std::string& units,
                          double tolerance);

/// The longest 1, 2 or 5 times a power of ten that is at most `at_most`
/// (1 when it is not positive and finite).
double niceLength(double at_most);

/// The silhouette of a triangle surface projected into a panel, as a path of
/// horizontal runs of grid cells of `cell` pixels.
std::string silhouettePath(const geometry::TriangleMesh& mesh,
                           const std::function<Eigen::Vector2d(const Eigen::Vector3d&)>& project,
                           double x0, double y0, double w, double h, double cell);

/// The discs of a point cloud projected into a panel, as one path (so
/// overlapping discs fill once): a circle of `radius_px` around each
/// projected point, written as two arcs.
std::string discsPath(const std::vector<Eigen::Vector3d>& points,
                      const std::function<Eigen::Vector2d(const Eigen::Vector3d&)>& project,
                      double radius_px);

}  // namespace cannula::visual::detail
