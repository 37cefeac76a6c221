// MeshObstacle's clean-up steps on their own (geometry/mesh_topology.h):
// welding, dropping repeated corners, the box of the vertices used, edge
// analysis and orientation, dangling zero-area triangles, welding open
// edges, the sign decision, renumbering, capping holes into a closed
// surface, and the description.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>
#include <string>

#include "geometry/mesh_sign_test_util.h"
#include "geometry/mesh_test_util.h"
#include "mesh_topology.h"

namespace cannula::geometry {
namespace {

using detail::Tri;
using Vec3 = Eigen::Vector3d;

const Vec3 kCentre(0.1, -0.2, 0.3);

// Six times the signed volume the triangles enclose (outward: positive).
double volume6(const std::vector<Tri>& tris, const std::vector<Vec3>& V) {
  double v = 0.0;
  for (const Tri& t : tris) v += V[t[0]].dot(V[t[1]].cross(V[t[2]]));
  return v;
}

// The mesh with each triangle on vertices of its own (every edge open).
TriangleMesh unshared(const TriangleMesh& m, double offset) {
  TriangleMesh s;
  for (const auto& t : m.triangles) {
    Tri u;
    for (int k = 0; k < 3; ++k) {
      s.vertices.push_back(m.vertices[t[k]] + Vec3::Constant(offset));
      u[k] = static_cast<int>(s.vertices.size()) - 1;
    }
    s.triangles.push_back(u);
  }
  return s;
}

TEST(MeshTopology, WeldsIdenticalCoordinatesOnlyAndSignedZeros) {
  const std::vector<Vec3> v = {{0, 0, 0}, {1, 0, 0}, {-0.0, 0, 0}, {1, 0, 0}, {1 + 1e-15, 0, 0}};
  const detail::WeldedVertices w = detail::weldVertices(v);
  ASSERT_EQ(w.vertices.size(), 3u);
  EXPECT_EQ(w.index, (std::vector<int>{0, 1, 0, 1, 2}));
  EXPECT_EQ(w.vertices[2], v[4]);
}

TEST(MeshTopology, RefusesVerticesThatAreNotFinite) {
  const std::vector<Vec3> v = {{0, 0, 0}, {1, 0, 0}, {NAN, 0, 0}};
  try {
    detail::weldVertices(v);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "vertex 2 is not finite");
  }
}

TEST(MeshTopology, DropsTrianglesWithRepeatedCornersAndFlagsZeroArea) {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0, 0}, {2, 0, 0}};
  m.triangles = {{0, 1, 2}, {0, 1, 3}, {0, 1, 4}, {2, 2, 1}};
  const detail::KeptTriangles k = detail::dropRepeatedCorners(m, detail::weldVertices(m.vertices));
  EXPECT_EQ(k.repeated_dropped, 2u);  // {0, 1, 3}: 3 welds to 1; {2, 2, 1}
  ASSERT_EQ(k.triangles.size(), 2u);
  EXPECT_EQ(k.triangles[1], (Tri{0, 1, 3}));  // vertex 4 is welded vertex 3
  EXPECT_EQ(k.zero_area, (std::vector<std::uint8_t>{0, 1}));
}

TEST(MeshTopology, RefusesBadIndicesAndMeshesWithNothingLeft) {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {0, 0, 0}};
  auto message = [](const TriangleMesh& mesh) {
    try {
      detail::dropRepeatedCorners(mesh, detail::weldVertices(mesh.vertices));
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  m.triangles = {{0, 1, 4}};
  EXPECT_EQ(message(m), "triangle 0 refers to vertex 4 of 4");
  m.triangles = {{0, 3, 1}};
  EXPECT_EQ(message(m), "no triangle with three distinct vertices");
  m.triangles = {{0, 1, 2}};
  EXPECT_EQ(message(m), "every triangle has zero area");
}

TEST(MeshTopology, BoxesOnlyTheVerticesUsedAndRefusesExtremeSizes) {
  const std::vector<Vec3> v = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}, {1e70, 0, 0}};
  const detail::UsedBox b = detail::boundUsedVertices({{0, 1, 2}}, v);
  EXPECT_EQ(b.box.min, Vec3(0, 0, 0));
  EXPECT_EQ(b.box.max, Vec3(1, 2, 0));
  EXPECT_EQ(b.diagonal, std::sqrt(5.0));
  EXPECT_THROW(detail::boundUsedVertices({{0, 1, 3}}, v), std::invalid_argument);
  const std::vector<Vec3> tiny = {{0, 0, 0}, {1e-51, 0, 0}, {0, 1e-51, 0}};
  EXPECT_THROW(detail::boundUsedVertices({{0, 1, 2}}, tiny), std::invalid_argument);
}

TEST(MeshTopology, ClosedSphereHasNoDefectsAndSymmetricNeighbours) {
  const TriangleMesh m = test::icosphere(2, 1.0, kCentre);
  const detail::Topology t = detail::analyseEdges(m.triangles, m.vertices, true);
  EXPECT_EQ(t.defects(), 0u);
  EXPECT_EQ(t.tris, m.triangles);  // already outward: nothing flipped
  for (std::size_t f = 0; f < t.tris.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int g = t.neighbour[f][k];
      ASSERT_GE(g, 0);
      int back = 0;
      for (int kg = 0; kg < 3; ++kg) back += t.neighbour[g][kg] == static_cast<int>(f);
      EXPECT_EQ(back, 1);
    }
}

TEST(MeshTopology, CountsOpenNonManifoldAndMisorientedEdges) {
  // The hole's rim: each of its edges is open.
  const TriangleMesh holed = test::holedSphere(2, 1.0, kCentre, 0.6);
  const detail::Topology h = detail::analyseEdges(holed.triangles, holed.vertices, true);
  EXPECT_GT(h.open, 0u);
  EXPECT_EQ(h.non_manifold + h.misoriented, 0u);
  std::size_t rim = 0;
  for (const auto& row : h.neighbour)
    for (int g : row) rim += g < 0;
  EXPECT_EQ(h.open, rim);
  // A fin on an edge: one edge of three uses, two open edges.
  TriangleMesh fin = test::icosphere(1, 1.0, kCentre);
  const Tri t = fin.triangles[5];
  fin.vertices.push_back(kCentre + Vec3(3, 0, 0));
  fin.triangles.push_back({t[0], t[1], static_cast<int>(fin.vertices.size()) - 1});
  const detail::Topology n = detail::analyseEdges(fin.triangles, fin.vertices, true);
  EXPECT_EQ(n.non_manifold, 1u);
  EXPECT_EQ(n.open, 2u);
  // Every third triangle reversed: trusted, each reversed triangle's three
  // edges disagree with its (unreversed) neighbours.
  const TriangleMesh flipped = test::flipped(test::icosphere(1, 1.0, kCentre), 3);
  const detail::Topology trusted = detail::analyseEdges(flipped.triangles, flipped.vertices, false);
  EXPECT_GT(trusted.misoriented, 0u);
  EXPECT_EQ(trusted.tris, flipped.triangles);
}

TEST(MeshTopology, OrientsEachComponentConsistentlyAndOutward) {
  // Every third triangle reversed, and a second sphere entirely inside out.
  TriangleMesh m = test::flipped(test::icosphere(1, 1.0, kCentre), 3);
  const TriangleMesh inner = test::flipped(test::icosphere(1, 0.5, kCentre), 1);
  const int off = static_cast<int>(m.vertices.size());
  for (const Vec3& v : inner.vertices) m.vertices.push_back(v);
  for (const Tri& t : inner.triangles) m.triangles.push_back({t[0] + off, t[1] + off, t[2] + off});
  const detail::Topology t = detail::analyseEdges(m.triangles, m.vertices, true);
  EXPECT_EQ(t.defects(), 0u);
  const std::size_t n_outer = m.triangles.size() - inner.triangles.size();
  const std::vector<Tri> outer(t.tris.begin(), t.tris.begin() + n_outer),
      nested(t.tris.begin() + n_outer, t.tris.end());
  EXPECT_GT(volume6(outer, m.vertices), 0.0);
  EXPECT_GT(volume6(nested, m.vertices), 0.0);  // solid, not a cavity
}

TEST(MeshTopology, DropsDanglingZeroAreaTrianglesOnly) {
  // A closed sphere plus a zero-area triangle hanging off one edge.
  TriangleMesh m = test::icosphere(1, 1.0, kCentre);
  const int a = m.triangles[0][0], b = m.triangles[0][1];
  m.vertices.push_back(2.0 * m.vertices[b] - m.vertices[a]);
  m.triangles.push_back({a, b, static_cast<int>(m.vertices.size()) - 1});
  detail::KeptTriangles kept = detail::dropRepeatedCorners(m, detail::weldVertices(m.vertices));
  detail::Topology topo = detail::analyseEdges(kept.triangles, m.vertices, true);
  ASSERT_GT(topo.defects(), 0u);
  MeshTopology report;
  detail::dropDanglingZeroArea(kept.triangles, kept.zero_area, m.vertices, true, topo, &report);
  EXPECT_EQ(topo.defects(), 0u);
  EXPECT_EQ(kept.triangles.size(), m.triangles.size() - 1);
  EXPECT_EQ(report.zero_area_kept, 0u);
  EXPECT_EQ(report.zero_area_dropped, 1u);
  // Zero-area slivers that close the sphere stay.
  const TriangleMesh s = test::sliveredSphere(1, 1.0, kCentre, {0.0, 0.0});
  kept = detail::dropRepeatedCorners(s, detail::weldVertices(s.vertices));
  topo = detail::analyseEdges(kept.triangles, s.vertices, true);
  report = MeshTopology{};
  detail::dropDanglingZeroArea(kept.triangles, kept.zero_area, s.vertices, true, topo, &report);
  EXPECT_EQ(topo.defects(), 0u);
  EXPECT_EQ(kept.triangles.size(), s.triangles.size());
  EXPECT_EQ(report.zero_area_kept, 2u);
  EXPECT_EQ(report.zero_area_dropped, 0u);
}

TEST(MeshTopology, WeldsOpenEdgeVerticesWithinTheToleranceWhenThatCloses) {
  // Every triangle on vertices of its own, half of them shifted by 1e-13.
  TriangleMesh m = unshared(test::icosphere(1, 1.0, kCentre), 0.0);
  for (std::size_t f = 0; f < m.triangles.size(); f += 2)
    for (int v : m.triangles[f]) m.vertices[v] += Vec3::Constant(1e-13);
  const detail::WeldedVertices w = detail::weldVertices(m.vertices);
  detail::KeptTriangles kept = detail::dropRepeatedCorners(m, w);
  const detail::UsedBox box = detail::boundUsedVertices(kept.triangles, w.vertices);
  detail::Topology topo = detail::analyseEdges(kept.triangles, w.vertices, true);
  const std::size_t open = topo.open;
  ASSERT_GT(open, 0u);
  MeshTopology report;
  // Below the shift: nothing moves.
  detail::weldOpenEdges(kept.triangles, w.vertices, true, 1e-14, box.box.min, topo, &report);
  EXPECT_EQ(report.vertices_snapped, 0u);
  EXPECT_EQ(topo.open, open);
  detail::weldOpenEdges(kept.triangles, w.vertices, true, 1e-9 * box.diagonal, box.box.min, topo,
                        &report);
  EXPECT_EQ(topo.defects(), 0u);
  EXPECT_EQ(topo.tris.size(), m.triangles.size());
  // The shifted and unshifted copies of the sphere's 42 vertices: one of
  // each pair moves.
  EXPECT_EQ(report.vertices_snapped, w.vertices.size() - 42);
}

TEST(MeshTopology, SnappingNeverMovesAVertexOfAClosedPart) {
  const TriangleMesh m = test::icosphere(1, 1.0, kCentre);
  std::vector<Tri> tris = m.triangles;
  // A tolerance larger than every edge: still nothing, no edge is open.
  EXPECT_EQ(detail::snapOpenVertices(tris, m.vertices, 10.0, kCentre - Vec3::Constant(1)), 0u);
  EXPECT_EQ(tris, m.triangles);
}

TEST(MeshTopology, DecidesTheSign) {
  EXPECT_EQ(detail::decideSign(false, true), MeshSign::kPseudonormal);
  EXPECT_EQ(detail::decideSign(false, false), MeshSign::kWindingNumber);
  EXPECT_EQ(detail::decideSign(true, true), MeshSign::kUnsigned);
  EXPECT_EQ(detail::decideSign(true, false), MeshSign::kUnsigned);
}

TEST(MeshTopology, KeepsTheVerticesUsedInOrderOfFirstUse) {
  const std::vector<Vec3> v = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}, {4, 0, 0}};
  std::vector<Tri> tris = {{3, 1, 4}, {4, 1, 0}};
  const std::vector<Vec3> kept = detail::keepUsedVertices(tris, v);
  EXPECT_EQ(kept, (std::vector<Vec3>{v[3], v[1], v[4], v[0]}));
  EXPECT_EQ(tris, (std::vector<Tri>{{0, 1, 2}, {2, 1, 3}}));
}

// The triangles plus caps traverse every edge once each way.
void expectClosedByCaps(const TriangleMesh& m, std::size_t holes) {
  std::vector<Vec3> V = m.vertices;
  std::size_t loops = 99;
  const std::vector<Tri> caps = detail::capHoles(m.triangles, V, &loops);
  EXPECT_EQ(loops, holes);
  std::vector<Tri> all = m.triangles;
  all.insert(all.end(), caps.begin(), caps.end());
  const detail::Topology t = detail::analyseEdges(all, V, false);
  EXPECT_EQ(t.defects(), 0u) << t.open << " open, " << t.non_manifold << " non-manifold, "
                             << t.misoriented << " misoriented";
}

TEST(MeshTopology, CapsHolesIntoAClosedSurface) {
  {
    SCOPED_TRACE("one hole");
    const TriangleMesh holed = test::holedSphere(3, 1.0, kCentre, 0.6);
    expectClosedByCaps(holed, 1);
    std::vector<Vec3> V = holed.vertices;
    std::size_t loops = 0;
    const std::vector<Tri> caps = detail::capHoles(holed.triangles, V, &loops);
    // A fan from the rim's centroid, appended to the vertices.
    ASSERT_EQ(V.size(), holed.vertices.size() + 1);
    for (const Tri& c : caps) EXPECT_EQ(c[0], static_cast<int>(V.size()) - 1);
    // The capped sphere still encloses its solid outward.
    std::vector<Tri> all = holed.triangles;
    all.insert(all.end(), caps.begin(), caps.end());
    std::vector<Vec3> shifted = V;
    for (Vec3& v : shifted) v -= kCentre;
    EXPECT_GT(volume6(all, shifted), 0.0);
  }
  {
    SCOPED_TRACE("two holes");
    TriangleMesh m = test::holedSphere(3, 1.0, kCentre, 0.6);
    std::vector<Tri> kept;
    for (const Tri& t : m.triangles) {
      const Vec3 g = (m.vertices[t[0]] + m.vertices[t[1]] + m.vertices[t[2]]) / 3.0 - kCentre;
      if (g.z() >= -0.6) kept.push_back(t);
    }
    m.triangles = kept;
    expectClosedByCaps(m, 2);
  }
  {
    SCOPED_TRACE("a single triangle: a loop of three, one cap triangle");
    TriangleMesh one;
    one.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    one.triangles = {{0, 1, 2}};
    std::vector<Vec3> V = one.vertices;
    std::size_t loops = 0;
    const std::vector<Tri> caps = detail::capHoles(one.triangles, V, &loops);
    EXPECT_EQ(loops, 1u);
    EXPECT_EQ(V.size(), 3u);
    ASSERT_EQ(caps.size(), 1u);
    expectClosedByCaps(one, 1);
  }
  {
    SCOPED_TRACE("closed: no caps");
    const TriangleMesh m = test::icosphere(1, 1.0, kCentre);
    std::vector<Vec3> V = m.vertices;
    std::size_t loops = 99;
    EXPECT_TRUE(detail::capHoles(m.triangles, V, &loops).empty());
    EXPECT_EQ(loops, 0u);
    EXPECT_EQ(V.size(), m.vertices.size());
  }
}

TEST(MeshTopology, DescribesWhatWasFoundAndDone) {
  MeshTopology t;
  EXPECT_EQ(detail::describeTopology(true, MeshSign::kPseudonormal, t),
            "closed; signed by pseudonormals");
  t.open_edges = 12;
  t.holes = 1;
  t.cap_triangles = 12;
  EXPECT_EQ(detail::describeTopology(false, MeshSign::kWindingNumber, t),
            "not closed (12 open edges, 0 non-manifold, 0 misoriented); inside decided by the "
            "generalised winding number, 1 hole capped (12 cap triangles, part of the obstacle)");
  t = MeshTopology{};
  t.zero_area_kept = 3;
  t.zero_area_dropped = 1;
  t.vertices_snapped = 4;
  EXPECT_EQ(detail::describeTopology(true, MeshSign::kUnsigned, t),
            "closed; a surface (unsigned distance), as asked; 3 zero-area triangles kept; 1 "
            "dangling zero-area triangles dropped; 4 open-edge vertices welded within 1e-9 of the "
            "box diagonal");
}

}  // namespace
}  // namespace cannula::geometry
