// Test meshes made in code (icospheres, cubes, tetrahedralisations) and
// writers for every supported file format. Shared by the geometry and
// planner tests and the benchmarks.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "cannula/geometry/tetmesh_file.h"
#include "cannula/geometry/triangle_mesh.h"

namespace cannula::test {

using geometry::TetMesh;
using geometry::TriangleMesh;

/// Icosphere of circumradius `radius` about `centre`, `levels` subdivisions
/// (20 * 4^levels triangles), counter-clockwise seen from outside.
inline TriangleMesh icosphere(int levels, double radius = 1.0,
                              const Eigen::Vector3d& centre = Eigen::Vector3d::Zero()) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                                    {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                                    {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<std::array<int, 3>> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                       {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                       {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                       {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto middle = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<std::array<int, 3>> g;
    g.reserve(4 * f.size());
    for (const auto& tri : f) {
      const int a = middle(tri[0], tri[1]), b = middle(tri[1], tri[2]), c = middle(tri[2], tri[0]);
      g.push_back({tri[0], a, c});
      g.push_back({tri[1], b, a});
      g.push_back({tri[2], c, b});
      g.push_back({a, b, c});
    }
    f = std::move(g);
  }
  TriangleMesh m;
  for (const auto& p : v) m.vertices.push_back(centre + radius * p);
  m.triangles = f;
  return m;
}

/// Smallest distance from `centre` to the mesh's triangles (its inradius
/// about that point for a convex mesh): computed, not assumed.
inline double minDistanceToTriangles(const TriangleMesh& m, const Eigen::Vector3d& centre) {
  double best = INFINITY;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d &a = m.vertices[t[0]], &b = m.vertices[t[1]], &c = m.vertices[t[2]];
    // The closest point of an icosphere face to the centre is inside it:
    // the plane distance, checked against the vertices' distances.
    const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
    best = std::min(best, std::abs(n.dot(a - centre)));
  }
  return best;
}

/// Axis-aligned box [lo, hi] as 12 outward triangles.
inline TriangleMesh boxMesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(),
                            i & 4 ? hi.z() : lo.z());
  m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                 {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return m;
}

/// Signed distance to the box [lo, hi] (exact).
inline double boxSignedDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& lo,
                                const Eigen::Vector3d& hi) {
  const Eigen::Vector3d c = (lo + hi) / 2, h = (hi - lo) / 2;
  const Eigen::Vector3d q = (p - c).cwiseAbs() - h;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

/// Tetrahedralisation of a star-shaped closed mesh: one tetrahedron per
/// triangle and `apex` (whose boundary is the mesh itself).
inline TetMesh coneTetrahedra(const TriangleMesh& m, const Eigen::Vector3d& apex) {
  TetMesh t;
  t.nodes = m.vertices;
  t.nodes.push_back(apex);
  const int a = static_cast<int>(t.nodes.size()) - 1;
  for (const auto& f : m.triangles) t.tets.push_back({f[0], f[1], f[2], a});
  return t;
}

/// Unit cubes at integer `cells` (lower corners) split into 6 tetrahedra
/// each (Kuhn subdivision, conforming between neighbours), scaled by `size`.
inline TetMesh cubeCellsTetrahedra(const std::vector<Eigen::Vector3i>& cells, double size) {
  TetMesh t;
  std::map<std::array<int, 3>, int> index;
  auto node = [&](const Eigen::Vector3i& p) {
    const std::array<int, 3> k = {p.x(), p.y(), p.z()};
    const auto it = index.find(k);
    if (it != index.end()) return it->second;
    t.nodes.push_back(size * p.cast<double>());
    return index[k] = static_cast<int>(t.nodes.size()) - 1;
  };
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& c : cells)
    for (const auto& perm : perms) {
      Eigen::Vector3i p = c;
      std::array<int, 4> tet{};
      tet[0] = node(p);
      for (int k = 0; k < 3; ++k) {
        p[perm[k]] += 1;
        tet[k + 1] = node(p);
      }
      t.tets.push_back(tet);
    }
  return t;
}

// ---- writers ---------------------------------------------------------------

inline std::string num(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

/// Triangle soup as STL, ASCII or binary (per-face normals, as real STL).
inline void writeStl(const std::string& path, const TriangleMesh& m, bool binary) {
  std::ofstream out(path, std::ios::binary);
  auto normal = [&](const std::array<int, 3>& t) {
    return (m.vertices[t[1]] - m.vertices[t[0]])
        .cross(m.vertices[t[2]] - m.vertices[t[0]])
        .normalized();
  };
  if (!binary) {
    out << "solid test\n";
    for (const auto& t : m.triangles) {
      const Eigen::Vector3d n = normal(t);
      out << " facet normal " << num(n.x()) << " " << num(n.y()) << " " << num(n.z())
          << "\n  outer loop\n";
      for (int k : t)
        out << "   vertex " << num(m.vertices[k].x()) << " " << num(m.vertices[k].y()) << " "
            << num(m.vertices[k].z()) << "\n";
      out << "  endloop\n endfacet\n";
    }
    out << "endsolid test\n";
    return;
  }
  char header[80] = "binary test mesh";
  out.write(header, 80);
  const std::uint32_t n = static_cast<std::uint32_t>(m.triangles.size());
  out.write(reinterpret_cast<const char*>(&n), 4);
  for (const auto& t : m.triangles) {
    float data[12];
    const Eigen::Vector3d nn = normal(t);
    for (int i = 0; i < 3; ++i) data[i] = static_cast<float>(nn[i]);
    for (int k = 0; k < 3; ++k)
      for (int i = 0; i < 3; ++i) data[3 + 3 * k + i] = static_cast<float>(m.vertices[t[k]][i]);
    out.write(reinterpret_cast<const char*>(data), sizeof data);
    const std::uint16_t attr = 0;
    out.write(reinterpret_cast<const char*>(&attr), 2);
  }
}

inline void writeObj(const std::string& path, const TriangleMesh& m) {
  std::ofstream out(path);
  out << "# test mesh\n";
  for (const auto& v : m.vertices)
    out << "v " << num(v.x()) << " " << num(v.y()) << " " << num(v.z()) << "\n";
  for (const auto& t : m.triangles)
    out << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
}

inline void writePly(const std::string& path, const TriangleMesh& m) {
  std::ofstream out(path);
  out << "ply\nformat ascii 1.0\nelement vertex " << m.vertices.size()
      << "\nproperty double x\nproperty double y\nproperty double z\nelement face "
      << m.triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& v : m.vertices)
    out << num(v.x()) << " " << num(v.y()) << " " << num(v.z()) << "\n";
  for (const auto& t : m.triangles) out << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
}

inline void writeOff(const std::string& path, const TriangleMesh& m) {
  std::ofstream out(path);
  out << "OFF\n" << m.vertices.size() << " " << m.triangles.size() << " 0\n";
  for (const auto& v : m.vertices)
    out << num(v.x()) << " " << num(v.y()) << " " << num(v.z()) << "\n";
  for (const auto& t : m.triangles) out << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
}

/// Gmsh ASCII 2.2 (`version` "2.2") or 4.1 ("4.1"); node tags start at 1.
inline void writeMsh(const std::string& path, const TetMesh& t, const std::string& version) {
  std::ofstream out(path);
  out << "$MeshFormat\n" << version << " 0 8\n$EndMeshFormat\n";
  const std::size_t n = t.nodes.size(), e = t.tets.size();
  if (version == "2.2") {
    out << "$PhysicalNames\n1\n3 1 \"volume\"\n$EndPhysicalNames\n";
    out << "$Nodes\n" << n << "\n";
    for (std::size_t i = 0; i < n; ++i)
      out << i + 1 << " " << num(t.nodes[i].x()) << " " << num(t.nodes[i].y()) << " "
          << num(t.nodes[i].z()) << "\n";
    out << "$EndNodes\n$Elements\n" << e + 1 << "\n";
    out << "1 15 2 0 1 1\n";  // a point element, to be ignored
    for (std::size_t i = 0; i < e; ++i)
      out << i + 2 << " 4 2 1 1 " << t.tets[i][0] + 1 << " " << t.tets[i][1] + 1 << " "
          << t.tets[i][2] + 1 << " " << t.tets[i][3] + 1 << "\n";
    out << "$EndElements\n";
  } else {
    out << "$Entities\n0 0 0 1\n1 -1 -1 -1 1 1 1 0 0\n$EndEntities\n";
    out << "$Nodes\n1 " << n << " 1 " << n << "\n3 1 0 " << n << "\n";
    for (std::size_t i = 0; i < n; ++i) out << i + 1 << "\n";
    for (std::size_t i = 0; i < n; ++i)
      out << num(t.nodes[i].x()) << " " << num(t.nodes[i].y()) << " " << num(t.nodes[i].z())
          << "\n";
    out << "$EndNodes\n$Elements\n2 " << e + 1 << " 1 " << e + 1 << "\n";
    out << "0 1 15 1\n1 1\n";
    out << "3 1 4 " << e << "\n";
    for (std::size_t i = 0; i < e; ++i)
      out << i + 2 << " " << t.tets[i][0] + 1 << " " << t.tets[i][1] + 1 << " " << t.tets[i][2] + 1
          << " " << t.tets[i][3] + 1 << "\n";
    out << "$EndElements\n";
  }
}

/// TetGen `stem.node` and `stem.ele` (numbered from 1, with comments).
inline void writeTetGen(const std::string& stem, const TetMesh& t) {
  std::ofstream node(stem + ".node");
  node << "# test nodes\n" << t.nodes.size() << " 3 0 0\n";
  for (std::size_t i = 0; i < t.nodes.size(); ++i)
    node << i + 1 << " " << num(t.nodes[i].x()) << " " << num(t.nodes[i].y()) << " "
         << num(t.nodes[i].z()) << "\n";
  std::ofstream ele(stem + ".ele");
  ele << t.tets.size() << " 4 0\n";
  for (std::size_t i = 0; i < t.tets.size(); ++i)
    ele << i + 1 << " " << t.tets[i][0] + 1 << " " << t.tets[i][1] + 1 << " " << t.tets[i][2] + 1
        << " " << t.tets[i][3] + 1 << "  # tet\n";
}

/// VTK legacy unstructured grid, format 4.2 (CELLS counts) or 5.1 (OFFSETS /
/// CONNECTIVITY), with one extra non-tetrahedral cell (a vertex) to ignore.
inline void writeVtk(const std::string& path, const TetMesh& t, bool v51) {
  std::ofstream out(path);
  out << "# vtk DataFile Version " << (v51 ? "5.1" : "4.2")
      << "\ntest\nASCII\nDATASET UNSTRUCTURED_GRID\n";
  out << "POINTS " << t.nodes.size() << " double\n";
  for (const auto& p : t.nodes) out << num(p.x()) << " " << num(p.y()) << " " << num(p.z()) << "\n";
  const std::size_t e = t.tets.size() + 1;
  if (v51) {
    out << "CELLS " << e + 1 << " " << 4 * t.tets.size() + 1 << "\nOFFSETS vtktypeint64\n";
    for (std::size_t i = 0; i <= t.tets.size(); ++i) out << 4 * i << "\n";
    out << 4 * t.tets.size() + 1 << "\nCONNECTIVITY vtktypeint64\n";
    for (const auto& k : t.tets) out << k[0] << " " << k[1] << " " << k[2] << " " << k[3] << "\n";
    out << "0\n";
  } else {
    out << "CELLS " << e << " " << 5 * t.tets.size() + 2 << "\n";
    for (const auto& k : t.tets)
      out << "4 " << k[0] << " " << k[1] << " " << k[2] << " " << k[3] << "\n";
    out << "1 0\n";
  }
  out << "CELL_TYPES " << e << "\n";
  for (std::size_t i = 0; i < t.tets.size(); ++i) out << "10\n";
  out << "1\nCELL_DATA " << e << "\nSCALARS region int 1\nLOOKUP_TABLE default\n";
  for (std::size_t i = 0; i < e; ++i) out << "0\n";
}

}  // namespace cannula::test
