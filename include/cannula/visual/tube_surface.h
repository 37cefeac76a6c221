/// @file
/// Closed triangle surfaces for drawing and export: a tube swept along a
/// circular arc (spheres: geometry/sphere_mesh.h). World frame, scene units.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "cannula/core/math.h"
#include "cannula/geometry/triangle_mesh.h"
#include "cannula/kinematics/backbone.h"
#include "cannula/kinematics/tube_set.h"

namespace cannula::visual {

/// How finely a tube is faceted.
struct TubeSurfaceOptions {
  /// Vertices around each ring (>= 3).
  int sides = 32;
  /// Largest bend angle (radians) between consecutive rings; straight arcs get two rings.
  double max_bend_angle = 3.0 * kPi / 180.0;
};

/// The closed surface of a tube of radius `radius` (scene units, > 0) swept
/// along `arc`: rings of `sides` vertices in the arc's own frames
/// (Arc::frame, rotation minimising for a circular arc), closed by a flat cap
/// at each end. Triangles are counter-clockwise seen from outside (outward
/// normals); every edge is shared by exactly two triangles. Empty when the arc
/// has zero length or the radius is not positive. A radius at or above the
/// arc's radius of curvature gives a self-intersecting (still closed) surface.
geometry::TriangleMesh tubeSurface(const kinematics::Arc& arc, double radius,
                                   const TubeSurfaceOptions& options = {});

/// The diameter each tube is drawn with (scene units): its own
/// `outer_diameter` where it has one; where it is 0 (the paper's bare
/// backbone), a visible default: 1 % of `scene_diagonal` (the diagonal of the
/// box holding the start, target, backbone and obstacles) for the outermost
/// tube, 80 % of that for each tube further in (so the tubes still look
/// telescoping), or 1 mm (given as `one_mm` in scene units) when the diagonal
/// is 0.
std::vector<double> drawnTubeDiameters(const std::vector<kinematics::Tube>& tubes,
                                       double scene_diagonal, double one_mm);

/// Signed volume enclosed by a closed mesh (divergence theorem): positive
/// when its triangles face outwards.
double enclosedVolume(const geometry::TriangleMesh& mesh);

}  // namespace cannula::visual
