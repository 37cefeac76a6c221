// Private to the geometry layer: the exact signed distance field of a union
// of lattice-aligned closed boxes (an octree's occupied leaves), by
// Euclidean distance transforms on a grid that refines the lattice.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/octree_obstacle.h"
#include "field_grid.h"

namespace cannula::geometry::detail {

struct VoxelField {
  Grid grid;
  std::vector<float> values;
};

/// The field of `lattice`'s boxes on a grid of lattice points: the lattice
/// refined m times where its cell is coarser than options.cell, else every
/// j-th of its points, with the grid's cell the largest such one at most
/// options.cell (within a relative 1e-6); the grid covers the boxes plus at
/// least options.margin. Every node's value is the exact signed distance of
/// the boxes' union (to float rounding), with the octree's conventions:
/// outside, the distance to the nearest box; inside (the node's cell, the
/// one whose lowest corner it is, lies in a box), minus the distance to the
/// nearest point of no box. The transforms run on the (refined) lattice's
/// points, about 9 bytes each while building.
///
/// Why exact: a node and the boxes lie on one integer lattice (units of the
/// fine cell), so the nearest point of a box to a node, the node clamped
/// into the box, is a lattice point, and the distance to a union of such
/// boxes is the distance to the nearest lattice point in it: a Euclidean
/// distance transform of the lattice points in a box (and, inside, of the
/// lattice points of the free cells' closures). Those points all lie on the
/// grid, which covers the boxes.
///
/// No value when that grid would exceed options.max_nodes or the axis limit
/// (the caller then samples the obstacle instead).
std::optional<VoxelField> buildFromVoxels(const OctreeObstacle::Lattice& lattice,
                                          const DistanceFieldOptions& options, unsigned workers);

/// Squared Euclidean distance transform in place, x fastest: on entry 0 at
/// the feature nodes and +infinity elsewhere; on exit each node's squared
/// distance (in cells) to the nearest feature node (+infinity when none).
/// Felzenszwalb and Huttenlocher's lower envelope of parabolas, one axis
/// after the other; lines of an axis go to `workers` threads.
void squaredDistanceTransform(std::vector<double>& f, const std::array<int, 3>& n,
                              unsigned workers);

}  // namespace cannula::geometry::detail
