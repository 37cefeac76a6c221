// The VTK readers (geometry/vtk_file.h) against files written by VTK itself:
// tests/data/vtk/write_vtk_models.py (python3-vtk9) writes a sphere, a cube of
// quads, a sphere of triangle strips and a Delaunay tetrahedral mesh in every
// encoding, each with what VTK's own reader reads back from it; each is read
// here and compared. Then hand-made malformed files, which need no VTK.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cannula/core/error.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/geometry/tetmesh_file.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

using Eigen::Vector3d;
using Tri = std::array<int, 3>;

// The script's sphere, cube and Delaunay point box.
const Vector3d kSphereCentre(0.25, -0.5, 1.0);
constexpr double kSphereRadius = 2.0;
const Vector3d kCubeLo(-1.0, -0.5, 0.25), kCubeHi(2.0, 1.5, 1.0);

struct Reference {
  std::vector<Vector3d> points;
  std::vector<Tri> triangles;  // vtkTriangleFilter's
  std::vector<std::vector<int>> polys, strips;
  std::vector<std::array<int, 4>> tets;
};

Reference readReference(const std::string& path) {
  std::ifstream in(path);
  Reference ref;
  std::string key;
  std::size_t n = 0;
  auto cells = [&](std::vector<std::vector<int>>& out) {
    for (std::size_t i = 0; i < n; ++i) {
      int k = 0;
      in >> k;
      std::vector<int> c(static_cast<std::size_t>(k));
      for (int& v : c) in >> v;
      out.push_back(c);
    }
  };
  while (in >> key >> n) {
    if (key == "points") {
      ref.points.resize(n);
      for (auto& p : ref.points) in >> p.x() >> p.y() >> p.z();
    } else if (key == "triangles") {
      ref.triangles.resize(n);
      for (auto& t : ref.triangles) in >> t[0] >> t[1] >> t[2];
    } else if (key == "polys") {
      cells(ref.polys);
    } else if (key == "strips") {
      cells(ref.strips);
    } else if (key == "tets") {
      ref.tets.resize(n);
      for (auto& t : ref.tets) in >> t[0] >> t[1] >> t[2] >> t[3];
    }
  }
  EXPECT_FALSE(ref.points.empty()) << path;
  return ref;
}

// A triangle with its smallest index first, orientation kept.
Tri rotated(Tri t) {
  while (t[0] != std::min({t[0], t[1], t[2]})) t = {t[1], t[2], t[0]};
  return t;
}

std::multiset<Tri> orientedSet(const std::vector<Tri>& ts) {
  std::multiset<Tri> out;
  for (const Tri& t : ts) out.insert(rotated(t));
  return out;
}

// Signed volume and area of triangles over points.
std::pair<double, double> volumeAndArea(const std::vector<Vector3d>& v,
                                        const std::vector<Tri>& ts) {
  double vol = 0, area = 0;
  for (const Tri& t : ts) {
    vol += v[t[0]].dot(v[t[1]].cross(v[t[2]])) / 6;
    area += (v[t[1]] - v[t[0]]).cross(v[t[2]] - v[t[0]]).norm() / 2;
  }
  return {vol, area};
}

ObstacleSpec fileSpec(ObstacleKind kind, const std::string& path) {
  ObstacleSpec spec;
  spec.kind = kind;
  spec.source = FileSource{};
  spec.file()->path = path;
  return spec;
}

// The files VTK wrote, once for the whole suite.
class VtkWrittenFiles : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (std::system("/usr/bin/python3 -c 'import vtk' >/dev/null 2>&1") != 0) {
      skip_ =
          "python3-vtk9 is not installed (/usr/bin/python3 cannot import vtk): the files written "
          "by VTK are not tested. scripts/install-deps.sh installs it.";
      return;
    }
    dir_ = new test::TempDir;
    const std::string script = std::string(CANNULA_TEST_DATA_DIR) + "/vtk/write_vtk_models.py";
    const std::string command = "/usr/bin/python3 " + script + " " + dir_->path().string() + " > " +
                                dir_->file("script.log") + " 2>&1";
    if (std::system(command.c_str()) != 0) {
      failure_ = "write_vtk_models.py failed: " + test::readText(dir_->file("script.log"));
      return;
    }
    std::ifstream manifest(dir_->file("manifest.txt"));
    std::string kind, name;
    while (manifest >> kind >> name) (kind == "tetmesh" ? tetmeshes_ : surfaces_).push_back(name);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (!skip_.empty()) GTEST_SKIP() << skip_;
    ASSERT_TRUE(failure_.empty()) << failure_;
  }
  static std::string file(const std::string& name) { return dir_->file(name); }

  static test::TempDir* dir_;
  static std::string skip_, failure_;
  static std::vector<std::string> surfaces_, tetmeshes_;
};
test::TempDir* VtkWrittenFiles::dir_ = nullptr;
std::string VtkWrittenFiles::skip_, VtkWrittenFiles::failure_;
std::vector<std::string> VtkWrittenFiles::surfaces_, VtkWrittenFiles::tetmeshes_;

// Float-typed ASCII (6 digits) is read by VTK into floats and by us into
// doubles: equal to float rounding. Binary data is equal bit for bit.
void expectSamePoints(const std::vector<Vector3d>& ours, const std::vector<Vector3d>& vtk,
                      const std::string& name) {
  ASSERT_EQ(ours.size(), vtk.size()) << name;
  const bool ascii = name.find("ascii") != std::string::npos;
  double worst = 0;
  for (std::size_t i = 0; i < ours.size(); ++i)
    for (int k = 0; k < 3; ++k)
      worst =
          std::max(worst, std::abs(ours[i][k] - vtk[i][k]) / std::max(1.0, std::abs(vtk[i][k])));
  EXPECT_LE(worst, ascii ? 1e-7 : 0.0) << name;
}

TEST_F(VtkWrittenFiles, EveryEncodingWasWritten) {
  // 4 legacy and 10 XML encodings of each of the 3 surfaces and the tetmesh.
  EXPECT_EQ(surfaces_.size(), 3u * 14u);
  EXPECT_EQ(tetmeshes_.size(), 14u);
}

TEST_F(VtkWrittenFiles, SurfacesReadAsVtkReadsThemWithItsTriangulation) {
  for (const std::string& name : surfaces_) {
    SCOPED_TRACE(name);
    const Reference ref = readReference(file(name) + ".ref");
    const TriangleMesh mesh = readMeshFile(file(name));
    expectSamePoints(mesh.vertices, ref.points, name);
    // Our triangles, in order: polygons fanned from their first point, then
    // the strips split with every other triangle flipped.
    std::vector<Tri> expected;
    for (const auto& c : ref.polys)
      for (std::size_t i = 1; i + 1 < c.size(); ++i) expected.push_back({c[0], c[i], c[i + 1]});
    for (const auto& c : ref.strips)
      for (std::size_t i = 0; i + 2 < c.size(); ++i)
        expected.push_back(i % 2 == 0 ? Tri{c[i], c[i + 1], c[i + 2]}
                                      : Tri{c[i + 1], c[i], c[i + 2]});
    EXPECT_EQ(mesh.triangles, expected);
    const bool only_triangles_and_strips = std::all_of(ref.polys.begin(), ref.polys.end(),
                                                       [](const auto& c) { return c.size() == 3; });
    if (only_triangles_and_strips) {
      // The very triangles, same orientation, vtkTriangleFilter gives.
      EXPECT_EQ(orientedSet(mesh.triangles), orientedSet(ref.triangles));
    } else {
      // Quads: VTK may cut along the other diagonal; a planar quad's two
      // cuts bound the same volume and area.
      const auto [vol, area] = volumeAndArea(mesh.vertices, mesh.triangles);
      const auto [ref_vol, ref_area] = volumeAndArea(ref.points, ref.triangles);
      EXPECT_NEAR(vol, ref_vol, 1e-12);
      EXPECT_NEAR(area, ref_area, 1e-12);
      EXPECT_GT(vol, 0) << "outward winding kept";
    }
  }
}

TEST_F(VtkWrittenFiles, SurfacesAreClosedObstaclesWithTheirShapesDistances) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (const std::string& name : surfaces_) {
    SCOPED_TRACE(name);
    const auto obstacle = loadMeshObstacle(fileSpec(ObstacleKind::kMesh, file(name)));
    ASSERT_TRUE(obstacle->closed()) << obstacle->describe();
    if (name.rfind("cube", 0) == 0) {
      EXPECT_NEAR(obstacle->signedDistance((kCubeLo + kCubeHi) / 2), -0.375, 1e-12);
      for (int i = 0; i < 50; ++i) {
        const Vector3d p(u(rng) * 3, u(rng) * 3, u(rng) * 3);
        EXPECT_NEAR(obstacle->signedDistance(p), test::boxSignedDistance(p, kCubeLo, kCubeHi),
                    1e-12)
            << p.transpose();
      }
      continue;
    }
    // The vertices lie on the sphere, so the surface lies in the shell
    // between it and the sphere of radius R - sag, sag the largest gap
    // between it and a triangle's plane: every distance is the sphere's
    // within sag.
    const Reference ref = readReference(file(name) + ".ref");
    double sag = 0;
    for (const Tri& t : ref.triangles) {
      const Vector3d a = ref.points[t[0]], b = ref.points[t[1]], c = ref.points[t[2]];
      const Vector3d n = (b - a).cross(c - a).normalized();
      sag = std::max(sag, kSphereRadius - std::abs(n.dot(a - kSphereCentre)));
    }
    sag += 1e-6;  // float coordinates
    ASSERT_LT(sag, 0.05);
    EXPECT_NEAR(obstacle->signedDistance(kSphereCentre), -kSphereRadius, sag);
    for (int i = 0; i < 50; ++i) {
      const Vector3d dir = Vector3d(u(rng), u(rng), u(rng)).normalized();
      for (const double r : {0.5, 1.5, 2.5, 4.0}) {
        const Vector3d p = kSphereCentre + r * dir;
        EXPECT_NEAR(obstacle->signedDistance(p), r - kSphereRadius, sag) << p.transpose();
      }
    }
  }
}

TEST_F(VtkWrittenFiles, TetMeshesReadAsVtkReadsThem) {
  for (const std::string& name : tetmeshes_) {
    SCOPED_TRACE(name);
    const Reference ref = readReference(file(name) + ".ref");
    const TetMesh mesh = readTetMeshFile(file(name));
    expectSamePoints(mesh.nodes, ref.points, name);
    EXPECT_EQ(mesh.tets, ref.tets);
    const auto obstacle = loadTetMeshObstacle(fileSpec(ObstacleKind::kTetMesh, file(name)));
    EXPECT_TRUE(obstacle->closed()) << obstacle->describe();
    // The Delaunay mesh of points in [-1,1]^2 x [0,2] is their convex hull.
    EXPECT_LT(obstacle->signedDistance({0, 0, 1}), -0.3);
    EXPECT_NEAR(obstacle->signedDistance({0, 0, 3}), 1.0, 0.3);
  }
}

TEST_F(VtkWrittenFiles, AnUnstructuredGridIsNotAMeshButATetmesh) {
  for (const std::string& name : tetmeshes_) {
    try {
      readMeshFile(file(name));
      ADD_FAILURE() << name << " read as a surface";
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(file(name) + ": ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find("\"tetmesh\""), std::string::npos) << e.what();
    }
  }
}

TEST_F(VtkWrittenFiles, ExtensionsAreCaseInsensitive) {
  const std::string upper = file("SPHERE.VTP"), legacy = file("SPHERE.VTK");
  std::filesystem::copy_file(file("sphere-appended-raw-zlib.vtp"), upper);
  std::filesystem::copy_file(file("sphere-legacy-binary-51.vtk"), legacy);
  EXPECT_EQ(readMeshFile(upper).triangles, readMeshFile(file("sphere-binary.vtp")).triangles);
  EXPECT_EQ(readMeshFile(legacy).triangles, readMeshFile(file("sphere-binary.vtp")).triangles);
}

// Every cut of a VTK-written binary file short of its end is an InputError
// naming the file (a truncated file may still parse when only attributes
// were cut off).
TEST_F(VtkWrittenFiles, TruncatedFilesAreInputErrors) {
  for (const std::string name :
       {"sphere-legacy-binary-51.vtk", "sphere-legacy-binary-42.vtk",
        "strips-appended-raw-zlib.vtp", "sphere-binary-zlib.vtp", "sphere-appended-base64.vtp",
        "tets-legacy-binary-51.vtk", "tets-appended-raw-zlib.vtu"}) {
    const std::string whole = test::readText(file(name));
    const std::string cut = file("cut-" + std::string(name));
    for (std::size_t size = 0; size < whole.size(); size += 1 + whole.size() / 97) {
      std::ofstream(cut, std::ios::binary) << whole.substr(0, size);
      try {
        if (name.rfind("tets", 0) == 0) {
          readTetMeshFile(cut);
        } else {
          readMeshFile(cut);
        }
      } catch (const InputError& e) {
        EXPECT_EQ(std::string(e.what()).rfind(cut + ": ", 0), 0u) << e.what();
      }
    }
  }
}

// --- Malformed files made by hand (no VTK needed) ---------------------------

std::string be32(std::uint32_t v) {
  std::string s(4, '\0');
  for (int i = 0; i < 4; ++i) s[i] = static_cast<char>(v >> (24 - 8 * i));
  return s;
}

std::string beFloat(float f) {
  std::uint32_t bits;
  std::memcpy(&bits, &f, 4);
  return be32(bits);
}

std::string base64(const std::string& bytes) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const auto b = [&](std::size_t j) {
      return j < bytes.size() ? static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[j]))
                              : 0u;
    };
    const std::uint32_t v = (b(i) << 16) | (b(i + 1) << 8) | b(i + 2);
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? k[(v >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? k[v & 63] : '=';
  }
  return out;
}

std::string le32(std::uint32_t v) {
  std::string s(4, '\0');
  std::memcpy(&s[0], &v, 4);
  return s;
}

// A tetrahedron's surface, counter-clockwise seen from outside.
const float kTetPoints[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
const int kTetFaces[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};

std::string legacyBinaryTet() {
  std::string s = "# vtk DataFile Version 4.2\ntet\nBINARY\nDATASET POLYDATA\nPOINTS 4 float\n";
  for (const auto& p : kTetPoints)
    for (float c : p) s += beFloat(c);
  s += "\nPOLYGONS 4 16\n";
  for (const auto& f : kTetFaces) {
    s += be32(3);
    for (int k : f) s += be32(static_cast<std::uint32_t>(k));
  }
  return s + "\n";
}

// A .vtp of the tetrahedron with inline base64 arrays (UInt32 headers).
std::string vtpTet(const std::string& points_text, const std::string& format = "binary",
                   const std::string& file_attrs = "") {
  std::string pts, conn, off;
  for (const auto& p : kTetPoints) pts.append(reinterpret_cast<const char*>(p), 12);
  for (const auto& f : kTetFaces)
    for (int k : f) conn += le32(static_cast<std::uint32_t>(k));
  for (int i = 1; i <= 4; ++i) off += le32(static_cast<std::uint32_t>(3 * i));
  const auto array = [&](const std::string& type, const std::string& name,
                         const std::string& bytes) {
    return "<DataArray type=\"" + type + "\" Name=\"" + name + "\" format=\"binary\">" +
           base64(le32(static_cast<std::uint32_t>(bytes.size())) + bytes) + "</DataArray>\n";
  };
  const std::string points = points_text.empty() ? base64(le32(48) + pts) : points_text;
  return "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" "
         "byte_order=\"LittleEndian\" header_type=\"UInt32\"" +
         file_attrs +
         ">\n<PolyData>\n<Piece NumberOfPoints=\"4\" NumberOfPolys=\"4\">\n<Points>\n"
         "<DataArray type=\"Float32\" NumberOfComponents=\"3\" format=\"" +
         format + "\">" + points + "</DataArray>\n</Points>\n<Polys>\n" +
         array("Int32", "connectivity", conn) + array("Int32", "offsets", off) +
         "</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n";
}

std::string readError(const std::string& path) {
  try {
    readMeshFile(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

void expectError(const std::string& path, const std::string& part) {
  const std::string e = readError(path);
  EXPECT_EQ(e.rfind(path + ": ", 0), 0u) << "no InputError naming the file: \"" << e << "\"";
  EXPECT_NE(e.find(part), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
}

TEST(VtkFiles, HandMadeTetrahedronReadsInEveryLayout) {
  test::TempDir dir;
  const std::string ascii =
      "# vtk DataFile Version 5.1\ntet\nASCII\nDATASET POLYDATA\n"
      "FIELD FieldData 1\nTIME 1 1 double\n0.5\n"
      "POINTS 4 float\n0 0 0 1 0 0 0 1 0 0 0 1\n"
      "LINES 2 2\nOFFSETS vtktypeint64\n0 2\nCONNECTIVITY vtktypeint64\n0 1\n"
      "POLYGONS 5 12\nOFFSETS vtktypeint64\n0 3 6 9 12\nCONNECTIVITY vtktypeint64\n"
      "0 2 1 0 1 3 0 3 2 1 2 3\nCELL_DATA 4\nSCALARS id int 1\nLOOKUP_TABLE default\n0 1 2 3\n";
  for (const std::string& path : {dir.write("a.vtk", ascii), dir.write("b.vtk", legacyBinaryTet()),
                                  dir.write("c.vtp", vtpTet(""))}) {
    const TriangleMesh m = readMeshFile(path);
    ASSERT_EQ(m.vertices.size(), 4u) << path;
    ASSERT_EQ(m.triangles.size(), 4u) << path;
    for (int f = 0; f < 4; ++f)
      EXPECT_EQ(m.triangles[f], (Tri{kTetFaces[f][0], kTetFaces[f][1], kTetFaces[f][2]})) << path;
    EXPECT_EQ(m.vertices[3], Vector3d(0, 0, 1)) << path;
  }
}

TEST(VtkFiles, MalformedLegacyFilesAreInputErrorsNamingTheFile) {
  test::TempDir dir;
  const std::string good = legacyBinaryTet();
  const std::size_t points_at = good.find("POINTS");
  // Truncated binary points and cells.
  expectError(dir.write("short-points.vtk", good.substr(0, points_at + 30)),
              "line 5: the header says 4 points");
  expectError(dir.write("short-cells.vtk", good.substr(0, good.size() - 9)),
              "the header says 16 values in the cell list");
  // A count larger than the file.
  std::string huge = good;
  huge.replace(points_at, 15, "POINTS 1000000000000 float\n");
  expectError(dir.write("huge.vtk", huge), "the header says 1000000000000 points");
  huge =
      "# vtk DataFile Version 5.1\nx\nBINARY\nDATASET POLYDATA\nPOINTS 0 float\n\n"
      "POLYGONS 4611686018427387904 4611686018427387904\nOFFSETS vtktypeint64\n";
  expectError(dir.write("huge-offsets.vtk", huge), "4611686018427387904 cell offsets");
  // An index out of range, a cell overrunning its list.
  std::string bad = good;
  bad.replace(bad.size() - 5, 4, be32(7));
  expectError(dir.write("index.vtk", bad), "polygon 3: point index 7 out of range (4 points)");
  bad = good;
  bad.replace(good.find("POLYGONS 4 16\n") + 14, 4, be32(1u << 30));
  expectError(dir.write("overrun.vtk", bad), "overruns the POLYGONS size 16");
  // A list that ends before its cells (read past the list before the fix
  // the ASan mutation run found).
  expectError(dir.write("ends.vtk",
                        "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\n"
                        "POINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 2 4\n3 0 1 2\n"),
              "line 7: POLYGONS size 4 ends before its 2 cells");
  // Wrong dataset type, unknown encoding, not VTK at all.
  std::string other = good;
  other.replace(other.find("POLYDATA"), 8, "STRUCTURED_POINTS");
  expectError(dir.write("grid.vtk", other), "line 4: dataset STRUCTURED_POINTS is neither");
  other = good;
  other.replace(other.find("BINARY"), 6, "BASE64");
  expectError(dir.write("enc.vtk", other), "line 3: unknown encoding \"BASE64\"");
  expectError(dir.write("solid.vtk", "solid x\nendsolid\n"), "not a VTK legacy file");
  expectError(dir.write("empty.vtk", ""), "not a VTK legacy file");
  // A non-finite coordinate, a non-number.
  bad = good;
  bad.replace(points_at + 15, 4, beFloat(NAN));
  expectError(dir.write("nan.vtk", bad), "point 0 has a coordinate that is not a finite number");
  expectError(dir.write("word.vtk",
                        "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\n"
                        "POINTS 3 float\n0 0 0 1 0 0 0 one 0\n"),
              "line 6: \"one\" is not a number");
  expectError(dir.write("lines.vtk",
                        "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\n"
                        "POINTS 2 float\n0 0 0 1 0 0\nLINES 1 3\n2 0 1\n"),
              "no triangles");
}

TEST(VtkFiles, MalformedXmlFilesAreInputErrorsNamingTheFile) {
  test::TempDir dir;
  const std::string good = vtpTet("");
  ASSERT_EQ(readError(dir.write("good.vtp", good)), "");
  // Bad base64, truncated base64, a byte count beyond the data.
  expectError(dir.write("b64.vtp", vtpTet("@@@@AAAA")), "truncated or bad base64 data");
  expectError(dir.write("short64.vtp", vtpTet(base64(le32(48) + std::string(20, '\0')))),
              "the header says 48 bytes");
  expectError(dir.write("count.vtp", vtpTet(base64(le32(4000000000u) + std::string(48, '\0')))),
              "the header says 4000000000 bytes, expected 48");
  // zlib: a stream that is not zlib, a block claiming far more than its
  // compressed bytes can hold, and a truncated header.
  const std::string z = " compressor=\"vtkZLibDataCompressor\"";
  const std::string zheader = le32(1) + le32(48) + le32(48) + le32(10);
  expectError(
      dir.write("zlib.vtp", vtpTet(base64(zheader) + base64(std::string(10, 'x')), "binary", z)),
      "bad zlib stream in block 0");
  expectError(
      dir.write("bomb.vtp", vtpTet(base64(le32(1) + le32(4000000000u) + le32(0) + le32(4) + "xxxx"),
                                   "binary", z)),
      "the compression header says 4000000000 bytes, expected 48");
  expectError(dir.write("zhead.vtp", vtpTet(base64(le32(1)), "binary", z)),
              "truncated or bad base64 data (the block size)");
  // Unknown format, encoding, compressor, byte order; wrong type.
  expectError(dir.write("format.vtp", vtpTet("0 0 0", "hex")), "unknown format \"hex\"");
  expectError(
      dir.write("compressor.vtp", vtpTet("", "binary", " compressor=\"vtkLZ4DataCompressor\"")),
      "compressor \"vtkLZ4DataCompressor\" is not supported");
  std::string other = good;
  other.replace(other.find("LittleEndian"), 12, "MiddleEndian");
  expectError(dir.write("order.vtp", other), "unknown byte_order \"MiddleEndian\"");
  other = good;
  other.replace(other.find("type=\"PolyData\""), 15, "type=\"ImageData\"");
  expectError(dir.write("image.vtp", other), "type \"ImageData\" is neither PolyData nor");
  // ASCII: too few values, a non-number; an index out of range.
  expectError(dir.write("few.vtp", vtpTet("0 0 0 1 0 0", "ascii")), "the header says 12 values");
  expectError(dir.write("nan.vtp", vtpTet("0 0 0 1 0 0 0 1 0 0 0 x", "ascii")),
              "\"x\" is not a valid value");
  std::string few_points = vtpTet("0 0 0 1 0 0 0 1 0", "ascii");
  few_points.replace(few_points.find("NumberOfPoints=\"4\""), 18, "NumberOfPoints=\"3\"");
  expectError(dir.write("index.vtp", few_points), "point index 3 out of range (3 points)");
  // Not XML, truncated XML, not VTK XML.
  expectError(dir.write("text.vtp", "hello"), "not well-formed XML");
  expectError(dir.write("cut.vtp", good.substr(0, good.size() / 2)), "not well-formed XML");
  expectError(dir.write("svg.vtp", "<svg></svg>"),
              "not a VTK XML file (the root element is <svg>)");
  // An empty foreign root: expat ends it after its start stopped the parse
  // (popped an empty stack before the fix libFuzzer found).
  expectError(dir.write("empty-root.vtp", "<VTKFi />"), "the root element is <VTKFi>");
  // Appended data: unknown encoding, offset past the end, no marker.
  const std::string head =
      "<VTKFile type=\"PolyData\" byte_order=\"LittleEndian\"><PolyData><Piece "
      "NumberOfPoints=\"4\" NumberOfPolys=\"0\"><Points><DataArray type=\"Float32\" "
      "NumberOfComponents=\"3\" format=\"appended\" offset=\"";
  expectError(dir.write("app-enc.vtp",
                        head + "0\"/></Points></Piece></PolyData>"
                               "<AppendedData encoding=\"hex\">_00</AppendedData></VTKFile>"),
              "unknown encoding \"hex\"");
  expectError(dir.write("app-off.vtp", head +
                                           "999\"/></Points></Piece></PolyData>"
                                           "<AppendedData encoding=\"raw\">_" +
                                           le32(48) + "</AppendedData></VTKFile>"),
              "offset \"999\" is not within the appended data");
  expectError(dir.write("app-short.vtp", head +
                                             "0\"/></Points></Piece></PolyData>"
                                             "<AppendedData encoding=\"raw\">_" +
                                             le32(48) + std::string(10, '\0')),
              "the header says 48 bytes");
  expectError(dir.write("app-none.vtp", head + "0\"/></Points></Piece></PolyData></VTKFile>"),
              "is appended but there is no <AppendedData>");
}

TEST(VtkFiles, BinaryTetrahedralGridsReadAsTetmeshes) {
  test::TempDir dir;
  std::string s =
      "# vtk DataFile Version 5.1\ntet\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n";
  for (const auto& p : kTetPoints)
    for (float c : p) s += beFloat(c);
  const auto be64 = [](std::uint64_t v) {
    return be32(static_cast<std::uint32_t>(v >> 32)) + be32(static_cast<std::uint32_t>(v));
  };
  s += "\nCELLS 2 4\nOFFSETS vtktypeint64\n" + be64(0) + be64(4) + "\nCONNECTIVITY vtktypeint64\n" +
       be64(0) + be64(1) + be64(2) + be64(3) + "\nCELL_TYPES 1\n" + be32(10) + "\n";
  const TetMesh mesh = readTetMeshFile(dir.write("t.vtk", s));
  ASSERT_EQ(mesh.tets.size(), 1u);
  EXPECT_EQ(mesh.tets[0], (std::array<int, 4>{0, 1, 2, 3}));
  // The same with a connectivity index past the points.
  std::string bad = s;
  bad.replace(bad.find("CONNECTIVITY vtktypeint64\n") + 26 + 24, 8, be64(9));
  try {
    readTetMeshFile(dir.write("bad.vtk", bad));
    ADD_FAILURE() << "read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.vtk: line 7: cell 0: point index 9 out of range"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace cannula::geometry
