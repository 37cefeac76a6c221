/// @file
/// Exports a plan as surface meshes for 3D Slicer, ParaView and other viewers:
/// PLY, STL, OBJ and VTK legacy polydata, in the scene's units and frame.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cannula/geometry/triangle_mesh.h"
#include "cannula/visual/plan_view.h"
#include "cannula/visual/tube_surface.h"

namespace cannula::visual {

enum class MeshFormat { kPly, kStl, kObj, kVtk };

/// The format named by the file's extension (".ply", ".stl", ".obj", ".vtk",
/// any case), or nothing.
std::optional<MeshFormat> formatFromPath(const std::string& path);

/// Whether the format can hold polylines (VTK LINES, OBJ `l`); PLY and STL
/// hold triangles only.
bool formatHasLines(MeshFormat format);

/// One exported object: triangles, or a polyline (the backbone); a point
/// cloud's object also holds its exported points (the spheres' centres).
struct ExportObject {
  /// Unique, file-name safe: "tube_NAME", "backbone", "obstacle_NAME".
  std::string name;
  geometry::TriangleMesh mesh;
  std::vector<Eigen::Vector3d> polyline;
  /// Written as points by the formats that hold them (VTK: one VERTICES
  /// cell; OBJ: a `p` element), dropped by PLY and STL.
  std::vector<Eigen::Vector3d> points;
};

struct ExportOptions {
  /// Add the backbone as a polyline (formats with lines only).
  bool backbone = false;
  /// Add the obstacles: spheres as geometry::sphereMesh, file meshes as
  /// loaded (after units and transform), via Obstacle::boundaryMesh, point
  /// clouds as a sphere per point (below).
  bool obstacles = false;
  TubeSurfaceOptions tube;
  /// Rings of a sphere obstacle's mesh (geometry::sphereMesh): 18 gives 1224 triangles.
  int sphere_rings = 18;
  /// A point cloud obstacle is exported as one object: a small sphere mesh
  /// of the ball radius and `cloud_sphere_rings` rings (3: 24 triangles, 14
  /// vertices) around each point, merged, for at most `max_cloud_points`
  /// points; a larger cloud is exported as an even subsample in file order
  /// (cloudSample) with a warning. 20000 points give 480k triangles, about
  /// the size of a CT skull surface.
  std::size_t max_cloud_points = 20000;
  int cloud_sphere_rings = 3;
  /// A plan without a configuration (a failed plan that made no attempt)
  /// gives the obstacles alone instead of an error (the 3D page draws the
  /// scene; export has nothing to write and refuses).
  bool allow_no_attempt = false;
};

/// The objects to export: one closed tube surface per tube with a positive
/// length (drawn diameter, see PlanView), then the backbone, then the
/// obstacles that have a surface or points (an obstacle without either, e.g.
/// an octree, is skipped and its name listed in `skipped` when given). A
/// point cloud exported as a subsample adds a line to `warnings` (when given)
/// naming the obstacle and the counts. Throws cannula::InputError when the
/// plan holds no configuration (unless options.allow_no_attempt).
std::vector<ExportObject> exportObjects(const PlanView& view, const ExportOptions& options,
                                        const std::string& plan_file,
                                        std::vector<std::string>* skipped = nullptr,
                                        std::vector<std::string>* warnings = nullptr);

/// The file content of `objects` in `format`. PLY is binary little endian and
/// STL binary (both merge all objects into one surface); OBJ writes an
/// `o NAME` group per object; VTK writes ASCII POLYDATA with POINTS, LINES
/// and POLYGONS and a cell scalar "object_id" (the object's index in
/// `objects`). `units` goes into the header or a comment. Polylines are
/// dropped by formats without lines (check formatHasLines first), points
/// (ExportObject::points) by PLY and STL; VTK writes them as a VERTICES cell
/// per object (before the LINES, in VTK's cell order), OBJ as a `p` element.
std::string encodeMeshes(const std::vector<ExportObject>& objects, MeshFormat format,
                         const std::string& units);

/// The files an export writes, as (path, content): `path` alone, or with
/// `split` one file per object named STEM.NAME.EXT beside `path`.
std::vector<std::pair<std::string, std::string>> exportFiles(
    const std::string& path, const std::vector<ExportObject>& objects, MeshFormat format,
    const std::string& units, bool split);

}  // namespace cannula::visual
