/// @file
/// A self-contained SVG picture of a plan: three orthographic views and an
/// oblique one, with the obstacles, the tubes, start, target and tip, scale
/// bars and the plan's key numbers. No scripts, fonts, images or links.
#pragma once

#include <cstddef>
#include <string>

#include "cannula/visual/plan_view.h"

namespace cannula::visual {

struct FigureOptions {
  /// Size of one of the four view panels, in SVG pixels.
  double panel_width = 460.0;
  double panel_height = 400.0;
  /// Mesh obstacles are drawn as their projected silhouette rasterised on a
  /// grid of cells this size (pixels), whatever their triangle count, so the
  /// file stays small (tens of kB per mesh) for meshes of 100k triangles.
  double mesh_cell = 2.0;
  /// Point cloud obstacles are drawn as a filled disc of the ball radius (at
  /// least 0.75 px) around each point, for at most this many points of each
  /// cloud; a larger cloud is drawn as an even subsample in file order
  /// (cloudSample) and the legend says "n of N points drawn". About 60 bytes a
  /// disc a panel: 2000 points add at most about 500 kB, whatever the cloud's size.
  std::size_t max_cloud_points = 2000;
  /// Title; empty: "cannula plan: SCENE NAME".
  std::string title;
};

/// The figure as SVG text. Views: "top" (x right, y up), "front" (x right,
/// z up), "side" (y right, z up), "oblique"; every view has the same scale.
/// Element classes a reader can rely on: g.view (id "view-NAME"),
/// polyline.tube (one per tube, stroke = the tube's colour, data-tube = its
/// name), circle.obstacle.sphere, path.obstacle.mesh (silhouette),
/// path.obstacle.points (a point cloud's discs; data-points = its point count,
/// data-drawn = the points drawn), text.points-note (in the legend),
/// path.obstacle.box (bounding box of an obstacle without a surface), rect.start,
/// path.target, circle.tolerance, circle.tip, g.scale-bar, g.legend,
/// text.numbers.
std::string renderFigure(const PlanView& view, const FigureOptions& options = {});

}  // namespace cannula::visual
