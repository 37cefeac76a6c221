/// @file
/// The one sphere tessellation, for every layer that draws, exports or
/// benchmarks spheres as triangles (world frame, scene units).
#pragma once

#include <Eigen/Core>

#include "cannula/geometry/triangle_mesh.h"

namespace cannula::geometry {

/// A closed triangulated sphere of centre `center_W` and radius `radius`: a
/// latitude-longitude grid of `rings` rings (>= 2) and 2 * rings meridians,
/// the poles single vertices on the z axis through the centre; every vertex
/// lies on the sphere (so the polyhedron lies inside it), every edge is
/// shared by two triangles, and triangles are counter-clockwise seen from
/// outside. 4 * rings * (rings - 1) triangles, 2 * rings * (rings - 1) + 2
/// vertices. Throws cannula::InputError (key "rings") for rings < 2.
TriangleMesh sphereMesh(const Eigen::Vector3d& center_W, double radius, int rings);

/// The ring count (>= 2) whose sphereMesh has the triangle count closest to
/// `triangles`.
int sphereRingsForTriangles(long triangles);

}  // namespace cannula::geometry
