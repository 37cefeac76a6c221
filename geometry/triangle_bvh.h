// Private to the geometry layer: a bounding-volume tree over triangles for
// MeshObstacle's two queries, the exact nearest triangle and the fast
// generalised winding number (Jacobson et al. 2013, evaluated as in Barill
// et al. 2018, "Fast winding numbers for soups and clouds").
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "cache_bytes.h"
#include "triangle_distance.h"

namespace cannula::geometry::detail {

/// Axis-aligned boxes, split at the median centroid of the longest axis
/// down to leaves of at most 8 triangles (depth about log2(n / 8)). Each node
/// also stores the three terms of Barill et al.'s second-order far-field
/// expansion of its triangles' winding number about their area-weighted
/// centroid (the integrals of the normal, and of the normal times the first
/// and second powers of the offset from the centroid), and the radius of a
/// ball about that centroid holding them. Immutable after construction;
/// queries are const and thread safe.
class TriangleBvh {
 public:
  using Tri = std::array<int, 3>;
  TriangleBvh() = default;
  /// Triangles index `vertices` (copied into the tree's own order).
  TriangleBvh(const std::vector<Eigen::Vector3d>& vertices, const std::vector<Tri>& triangles);

  struct Nearest {
    int triangle = -1;  ///< index into the constructor's triangles; -1: none
    double distance2 = INFINITY;
    TrianglePoint point;  ///< on that triangle, feature by its corners
  };
  /// The nearest triangle to p (branch and bound: exact) among those whose
  /// squared distance is below max_distance2: the search prunes every node
  /// at least that far, so a small bound makes a far point cheap.
  /// triangle = -1 when no triangle's squared distance compares below
  /// max_distance2 (for infinity: p not finite, or so far away that squares
  /// overflow).
  Nearest nearest(const Eigen::Vector3d& p, double max_distance2 = INFINITY) const;

  /// Generalised winding number of p: the solid angles of the triangles
  /// over 4 pi (1 inside a closed outward surface, 0 outside, an integer
  /// off the surface of any closed cycle of triangles). A node whose ball
  /// (radius r about its centroid) is farther than beta * r from p counts by
  /// its expansion (error about (1 / beta)^3 of its solid angle),
  /// every other triangle exactly. beta <= 0: every triangle exactly.
  double windingNumber(const Eigen::Vector3d& p, double beta) const;

  bool empty() const { return nodes_.empty(); }

  /// Appends the tree to `out` (the disk cache's mesh entries), so that
  /// read() rebuilds one answering every query bit for bit alike.
  void write(ByteWriter& out) const;
  /// Reads what write() wrote for a tree over `triangles` triangles; false
  /// (and the tree unusable) when the bytes are short or not a well-formed
  /// tree: every index in range, children after their parent, so no query
  /// reads out of bounds or loops.
  bool read(ByteReader& in, std::size_t triangles);

 private:
  struct Node {
    Eigen::Vector3d lo, hi;  // box of the node's triangles
    int first = 0;           // leaf: first triangle; inner: right child (left is next)
    int count = 0;           // leaf: triangle count; inner: 0
  };
  struct Expansion {
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // area-weighted centroid
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // sum of area * unit normal
    Eigen::Matrix3d moment = Eigen::Matrix3d::Zero();  // integral of n (x - centre)^T
    // integral of n_i (x - centre)(x - centre)^T, one matrix per component i
    std::array<Eigen::Matrix3d, 3> second{Eigen::Matrix3d::Zero(), Eigen::Matrix3d::Zero(),
                                          Eigen::Matrix3d::Zero()};
    double radius = 0.0;
    double area = 0.0;
  };
  struct Corners {
    Eigen::Vector3d a, b, c;
    // Unit normal and n . a: |n . p - offset| bounds the distance from below
    // (zero normal for a sliver, whose normal rounding decides).
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    double offset = 0.0;
  };
  // The nearest search's tree: per inner node both children's boxes (float,
  // rounded outward), so a visit reads one cache line. A child >= 0 is an
  // inner node of near_, < 0 the leaf of triangles ~child .. + count.
  struct alignas(64) NearNode {
    float lo[2][3], hi[2][3];
    std::int32_t child[2];
    std::uint8_t count[2];
  };
  int build(std::vector<int>& order, int begin, int end,
            const std::vector<Eigen::Vector3d>& centroid);
  std::int32_t buildNear(int node);

  std::vector<NearNode> near_;
  Eigen::Vector3d root_lo_ = Eigen::Vector3d::Zero(), root_hi_ = Eigen::Vector3d::Zero();
  std::vector<Node> nodes_;
  std::vector<Expansion> expansion_;
  std::vector<Corners> corners_;  // in tree order
  std::vector<int> id_;           // tree order -> constructor index
};

}  // namespace cannula::geometry::detail
