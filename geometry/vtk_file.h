// Private to the geometry layer: VTK files read by our own code (no VTK
// library): legacy `.vtk` (ASCII and BINARY, formats up to 5.1) and XML
// `.vtp` / `.vtu` (ascii, base64 and appended raw or base64 data, zlib
// compressed or not, either byte order). Every count read from a file is
// checked against what the file can hold before anything is allocated for it;
// bad input throws cannula::InputError naming the file and the line or
// element.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "cannula/geometry/triangle_mesh.h"

namespace cannula::geometry::detail {

/// Cells as VTK stores them: cell i has the points
/// connectivity[offsets[i]] .. connectivity[offsets[i + 1] - 1]; offsets has
/// one entry more than there are cells (offsets[0] == 0), or none when empty.
struct VtkCells {
  std::vector<std::int64_t> offsets;
  std::vector<std::int64_t> connectivity;
  std::size_t size() const { return offsets.empty() ? 0 : offsets.size() - 1; }
};

/// The geometry of a VTK data set (file coordinates). Attributes (point and
/// cell data, field data) are skipped.
struct VtkDataSet {
  /// "POLYDATA", "UNSTRUCTURED_GRID", or another legacy name as read
  /// ("STRUCTURED_POINTS", ...); XML types are given their legacy names.
  std::string type;
  std::vector<Eigen::Vector3d> points;
  VtkCells polys, strips;  ///< POLYDATA
  VtkCells cells;          ///< UNSTRUCTURED_GRID
  std::vector<std::int64_t> cell_types;
  /// Where each unstructured-grid cell came from, for messages ("line 9").
  std::string cells_where;
};

/// Reads a legacy `.vtk` file (POLYDATA or UNSTRUCTURED_GRID, ASCII or
/// BINARY). Other data set types are refused, naming the type. Point indices
/// are checked by vtkSurface and vtkTetrahedra; coordinates to be finite.
VtkDataSet readVtkLegacyFile(const std::string& path);

/// Reads an XML `.vtp` (PolyData) or `.vtu` (UnstructuredGrid) file; several
/// pieces are joined. Same checks as readVtkLegacyFile.
VtkDataSet readVtkXmlFile(const std::string& path);

/// Reads `.vtk`, `.vtp` or `.vtu` by extension (case-insensitive).
VtkDataSet readVtkFile(const std::string& path);

/// The triangles of a POLYDATA data set: polygons fan-triangulated from
/// their first point, strips split as VTK does (every other triangle
/// flipped), so the winding is the file's; vertices and lines dropped.
/// Throws cannula::InputError naming `path` when the data set is not
/// POLYDATA (an UNSTRUCTURED_GRID is pointed to the `tetmesh` obstacle) or
/// has no triangles.
TriangleMesh vtkSurface(const VtkDataSet& data, const std::string& path);

/// The tetrahedra of an UNSTRUCTURED_GRID (cell types 10 and 24, corners
/// only). Throws cannula::InputError naming `path` when there are none.
std::vector<std::array<int, 4>> vtkTetrahedra(const VtkDataSet& data, const std::string& path);

/// True for the extensions readVtkFile reads: "vtk", "vtp", "vtu" (given
/// lower case, without the dot).
bool isVtkExtension(const std::string& lower_ext);

}  // namespace cannula::geometry::detail
