/// @file
/// `cannula view`: a plan in its scene as one self-contained HTML page with
/// an interactive 3D view (three.js, inlined when the page is written, so
/// the page works offline and makes no network request).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "cannula/geometry/triangle_mesh.h"
#include "cannula/visual/plan_view.h"

namespace cannula::visual {

/// The WebGL library the page inlines: three.js's UMD build and the
/// OrbitControls of its examples (Debian's libjs-three, release 111).
struct ThreeJs {
  std::string three;           ///< three.min.js
  std::string orbit_controls;  ///< examples/js/controls/OrbitControls.js
};

/// Where libjs-three installs three.js (/usr/share/javascript/three).
std::string defaultThreeJsFolder();

/// Reads FOLDER/three.min.js and FOLDER/examples/js/controls/OrbitControls.js.
/// Throws cannula::InputError naming the missing file (and the package that
/// has it) when either cannot be read or is empty.
ThreeJs loadThreeJs(const std::string& folder);

struct PageOptions {
  /// The most triangles the page draws for all obstacles together, shared
  /// max-min fairly (a surface smaller than an equal share of what is left
  /// is drawn whole; the larger ones split the rest equally). A surface over
  /// its share is decimated (decimateMesh) and the page says so. Tubes are
  /// never decimated.
  std::size_t max_obstacle_triangles = 300000;
  /// Most points of one point cloud (each drawn as a small sphere).
  std::size_t max_cloud_points = 20000;
};

/// What the page holds beyond the plan (the command line prints it).
struct PageSummary {
  std::size_t triangles = 0;       ///< drawn, tubes and obstacles
  std::vector<std::string> notes;  ///< decimated, subsampled or skipped obstacles
};

/// The page: obstacles (toggle per obstacle), tubes at their drawn diameters
/// (PlanView), the backbone, target with its tolerance sphere, entry and tip,
/// orbit/zoom/pan, and the plan's numbers. Throws cannula::InputError when the
/// plan holds no configuration.
std::string renderPlanPage(const PlanView& view, const std::string& plan_file, const ThreeJs& js,
                           const PageOptions& options = {}, PageSummary* summary = nullptr);

/// Vertex clustering on a uniform grid: the finest grid (cells along the
/// box's longest side halved from 2^12, then bisected) whose merged mesh has
/// at most `max_triangles` triangles; vertices of a cell merge at their mean,
/// and triangles that collapse or repeat are dropped. The mesh itself when
/// it is small enough. `cell` (when given) receives the grid spacing used (0
/// when not decimated).
geometry::TriangleMesh decimateMesh(const geometry::TriangleMesh& mesh, std::size_t max_triangles,
                                    double* cell = nullptr);

}  // namespace cannula::visual
