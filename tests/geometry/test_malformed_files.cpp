// Hostile and malformed obstacle files (issue 10): only regular files are
// read, header counts are checked against the file's size before anything is
// allocated, assimp runs in an isolated child, the tetmesh readers parse and
// count without overflow. Every failure is an InputError naming the file.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "cannula/core/error.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/geometry/tetmesh_file.h"
#include "geometry/mesh_test_util.h"
#include "safe_import.h"
#include "test_util.h"

// As in safe_import.cpp: sanitizers get no address-space limit.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define CANNULA_TEST_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
#define CANNULA_TEST_SANITIZED 1
#endif
#endif

namespace cannula::geometry {
namespace {

ObstacleSpec fileSpec(const std::string& type, const std::string& path) {
  ObstacleSpec spec;
  spec.kind = *geometry::parseObstacleKind(type);
  spec.source = geometry::FileSource{};
  spec.file()->path = path;
  return spec;
}

std::string loadError(const ObstacleSpec& spec) {
  try {
    loadObstacle(spec);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

bool has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// The load runs in a death-test child under an alarm, so a reader that blocks
// (a FIFO), never ends (/dev/zero) or aborts fails the test instead of
// hanging or killing it. The child prints the InputError and exits with 2.
void expectInputErrorWithin(const ObstacleSpec& spec, const std::string& message_regex) {
  EXPECT_EXIT(
      {
        ::alarm(30);
        try {
          loadObstacle(spec);
        } catch (const InputError& e) {
          std::fprintf(stderr, "%s\n", e.what());
          std::_Exit(2);
        } catch (const std::exception& e) {
          std::fprintf(stderr, "not an InputError: %s\n", e.what());
          std::_Exit(1);
        }
        std::_Exit(0);
      },
      ::testing::ExitedWithCode(2), message_regex)
      << kindName(spec.kind) << " " << spec.path();
}

std::string le32(std::uint32_t v) {
  std::string s(4, '\0');
  std::memcpy(&s[0], &v, 4);
  return s;
}

// A tetrahedron's corners as ASCII PLY text.
const char* kPlyHeader =
    "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
    "property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n";
const char* kPlyBody = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

TEST(MalformedFiles, FifoIsRefusedBeforeOpeningItForEveryType) {
  test::TempDir dir;
  for (const auto& [type, name] : std::vector<std::pair<std::string, std::string>>{
           {"mesh", "pipe.stl"}, {"tetmesh", "pipe.msh"}, {"octomap", "pipe.bt"}}) {
    const std::string path = dir.file(name);
    ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0);
    ObstacleSpec spec = fileSpec(type, path);
    spec.scene_file = "scene.json";
    spec.key = "obstacles[3]";
    // One line naming the scene, the key and the file.
    expectInputErrorWithin(spec, "^scene\\.json: obstacles\\[3\\]\\.file: .*" + name +
                                     ".*FIFO \\(named pipe\\), not a regular file\n$");
  }
}

TEST(MalformedFiles, DevicesAndFoldersAreRefused) {
  test::TempDir dir;
  for (const std::string type : {"mesh", "tetmesh", "octomap"}) {
    for (const std::string& path : {std::string("/dev/zero"), std::string("/dev/urandom")}) {
      expectInputErrorWithin(fileSpec(type, path), path + ".*character device, not a regular file");
    }
    const std::string e = loadError(fileSpec(type, dir.path().string()));
    EXPECT_TRUE(has(e, dir.path().string()) && has(e, "is a folder")) << type << ": " << e;
  }
  // The tetmesh readers pick the format by extension: a device behind a
  // known extension is refused the same way.
  const std::string link = dir.file("zero.vtk");
  ASSERT_EQ(::symlink("/dev/zero", link.c_str()), 0);
  expectInputErrorWithin(fileSpec("tetmesh", link), "zero\\.vtk.*character device");
  const std::string mesh_link = dir.file("zero.ply");
  ASSERT_EQ(::symlink("/dev/zero", mesh_link.c_str()), 0);
  expectInputErrorWithin(fileSpec("mesh", mesh_link), "zero\\.ply.*character device");
  // The VTK readers (ours, in this process) likewise, and a FIFO behind a
  // VTK name is refused before it is opened.
  for (const auto& [type, name] : std::vector<std::pair<std::string, std::string>>{
           {"mesh", "zero.vtp"}, {"mesh", "zero.VTK"}, {"tetmesh", "zero.vtu"}}) {
    const std::string vtk_link = dir.file(name);
    ASSERT_EQ(::symlink("/dev/zero", vtk_link.c_str()), 0);
    expectInputErrorWithin(fileSpec(type, vtk_link), name + ".*character device");
  }
  const std::string fifo = dir.file("pipe.vtp");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  expectInputErrorWithin(fileSpec("mesh", fifo), "pipe\\.vtp.*FIFO \\(named pipe\\)");
}

TEST(MalformedFiles, BinaryStlCountMustMatchTheFileSize) {
  test::TempDir dir;
  const std::string header(80, ' ');
  // 2^31 triangles in an 84-byte file; 2^31 + 1 in a file of one triangle,
  // where assimp's 32-bit 84 + 50 n wraps to the file's size.
  const std::string huge = dir.write("huge.stl", header + le32(0x80000000u));
  const std::string wrap =
      dir.write("wrap.stl", header + le32(0x80000001u) + std::string(50, '\0'));
  for (const std::string& path : {huge, wrap}) {
    const std::string e = loadError(fileSpec("mesh", path));
    EXPECT_EQ(e.rfind(path + ": the binary STL header says 21474836", 0), 0u) << e;
    EXPECT_TRUE(has(e, "triangles")) << e;
  }
  // A correct binary STL still loads, and one triangle short is refused.
  const TriangleMesh ico = test::icosphere(1);
  test::writeStl(dir.file("ok.stl"), ico, true);
  EXPECT_EQ(readMeshFile(dir.file("ok.stl")).triangles.size(), ico.triangles.size());
  const std::string bytes = test::readText(dir.file("ok.stl"));
  const std::string short_path = dir.write("short.stl", bytes.substr(0, bytes.size() - 50));
  EXPECT_TRUE(has(loadError(fileSpec("mesh", short_path)), "80 triangles")) << short_path;
}

TEST(MalformedFiles, PlyCountsAreCheckedBeforeTheImport) {
  test::TempDir dir;
  // Claiming 99,999,999 vertices: assimp loops over them for minutes.
  std::string text = std::string(kPlyHeader) + kPlyBody;
  text.replace(text.find("vertex 4"), 8, "vertex 99999999");
  const std::string ascii = dir.write("many.ply", text);
  expectInputErrorWithin(fileSpec("mesh", ascii),
                         "many\\.ply: line 3: the header says 99999999 vertex elements \\(at least "
                         "6 bytes each\\) but the file has only [0-9]+ bytes for them");
  // Binary: 12 bytes a vertex.
  const std::string binary =
      dir.write("many-bin.ply",
                "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float "
                "x\nproperty float y\nproperty float z\nend_header\n" +
                    std::string(48, '\0'));
  EXPECT_TRUE(has(loadError(fileSpec("mesh", binary)), "(at least 12 bytes each)"))
      << loadError(fileSpec("mesh", binary));
  // A count past 32 bits (assimp's counts wrap) and an unknown type.
  text = std::string(kPlyHeader) + kPlyBody;
  text.replace(text.find("face 4"), 6, "face 4294967300");
  EXPECT_TRUE(has(loadError(fileSpec("mesh", dir.write("wide.ply", text))), "line 7: "));
  text = std::string(kPlyHeader) + kPlyBody;
  text.replace(text.find("float x"), 7, "quad x");
  EXPECT_TRUE(has(loadError(fileSpec("mesh", dir.write("type.ply", text))), "line 4: "));
  // The well-formed file loads (through the isolated import).
  const TriangleMesh m = readMeshFile(dir.write("ok.ply", std::string(kPlyHeader) + kPlyBody));
  EXPECT_EQ(m.vertices.size(), 4u);
  EXPECT_EQ(m.triangles.size(), 4u);
}

TEST(MalformedFiles, OffCountsAreCheckedBeforeTheImport) {
  test::TempDir dir;
  const std::string body = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  // assimp allocates 4e9 faces (64 GB) before reading one: std::bad_alloc.
  const std::string faces = dir.write("faces.off", "OFF\n4 4000000000 0\n" + body);
  EXPECT_EQ(loadError(fileSpec("mesh", faces)),
            faces +
                ": the header says 4000000000 faces (at least 2 bytes each) but the file has "
                "only " +
                std::to_string(body.size() + 3 - 4 * 6) + " bytes for them");
  const std::string vertices = dir.write("vertices.off", "# comment\nOFF 99999999 4 0\n" + body);
  EXPECT_TRUE(has(loadError(fileSpec("mesh", vertices)), "99999999 vertices"));
  EXPECT_TRUE(has(
      loadError(fileSpec("mesh", dir.write("wide.off", "OFF\n4 99999999999 0\n" + body))), "2^32"));
  const TriangleMesh m = readMeshFile(dir.write("ok.off", "OFF\n4 4 0\n" + body));
  EXPECT_EQ(m.triangles.size(), 4u);
}

TEST(MalformedFiles, AssimpAbortOnAnEmptyFaceIsAnInputError) {
  // A face with no vertex index makes assimp 5.2's triangulation step fail
  // its ai_assert (TriangulateProcess.cpp: numOut != pMesh->mNumFaces) and
  // abort the process; the isolated import reports it instead.
  test::TempDir dir;
  std::string text = std::string(kPlyHeader) + kPlyBody;
  text.replace(text.find("3 0 2 1\n"), 8, "0\n");
  const std::string path = dir.write("empty-face.ply", text);
  expectInputErrorWithin(fileSpec("mesh", path), "empty-face\\.ply: cannot read the mesh: ");
  const std::string e = loadError(fileSpec("mesh", path));
  EXPECT_EQ(e.rfind(path + ": cannot read the mesh: ", 0), 0u) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
}

TEST(MalformedFiles, PlyListOfBillionsOfValuesFailsWithinTheImportsMemoryLimit) {
  // A face claiming 2e9 indices: assimp zero-fills a 16 GB list for it (the
  // machine's memory for a minute, until the time limit killed it); the
  // child's address-space limit makes it an out-of-memory error at once.
#ifdef CANNULA_TEST_SANITIZED
  GTEST_SKIP() << "no address-space limit under sanitizers (their shadow memory)";
#endif
  test::TempDir dir;
  std::string text = std::string(kPlyHeader) + kPlyBody;
  text.replace(text.find("3 0 2 1\n"), 8, "2000000000 0 2 1\n");
  const std::string path = dir.write("long-list.ply", text);
  const std::string e = loadError(fileSpec("mesh", path));
  EXPECT_EQ(e.rfind(path + ": cannot read the mesh: ", 0), 0u) << e;
  EXPECT_TRUE(has(e, "out of memory") || has(e, "crashed")) << e;
}

TEST(MalformedFiles, IsolatedWorkReportsCrashesHangsAndErrorsAsInputErrors) {
  auto run = [](const std::function<std::string()>& work, double timeout = 60.0) {
    detail::IsolationLimits limits;
    limits.timeout_s = timeout;
    try {
      return "returned " + detail::runIsolated("f.ply", "cannot read the mesh", work, limits);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
  };
  const std::string segv = run([]() -> std::string {
    std::fprintf(stderr, "about to crash\n");
    ::raise(SIGSEGV);
    return "";
  });
  EXPECT_EQ(segv.rfind("f.ply: cannot read the mesh: the importer crashed (killed by signal 11", 0),
            0u)
      << segv;
  EXPECT_TRUE(has(segv, "about to crash")) << segv;  // what it printed, captured
  const std::string abort = run([]() -> std::string { std::abort(); });
  EXPECT_TRUE(has(abort, "killed by signal 6")) << abort;
  const std::string exited = run([]() -> std::string { std::_Exit(7); });
  EXPECT_TRUE(has(exited, "exited with status 7")) << exited;
  const std::string hang = run(
      []() -> std::string {
        for (;;) ::pause();
      },
      0.5);
  EXPECT_EQ(hang, "f.ply: cannot read the mesh: the importer did not finish within 0.5 s");
  EXPECT_EQ(run([]() -> std::string { throwInputError("f.ply", "line 3", "bad"); }),
            "f.ply: line 3: bad");
  EXPECT_EQ(run([]() -> std::string { throw std::bad_alloc(); }),
            "f.ply: cannot read the mesh: out of memory: more than the import may take (corrupt "
            "counts or sizes?)");
  // A large answer arrives whole, and nothing the child prints reaches this
  // process's output.
  std::string big(5 << 20, '\0');
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = static_cast<char>(i * 7919 % 251);
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  const std::string got = run([&] {
    std::printf("noise\n");
    std::fprintf(stderr, "noise\n");
    return big;
  });
  EXPECT_EQ(::testing::internal::GetCapturedStdout(), "");
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_TRUE(got == "returned " + big) << got.size();
}

std::string bt(const std::string& size, const std::string& res) {
  // The text header, then the root's two child bytes: child 0 an occupied leaf.
  return "# Octomap OcTree binary file\nid OcTree\nsize " + size + "\nres " + res + "\ndata\n" +
         std::string("\x02\x00", 2);
}

TEST(MalformedFiles, OctomapHeaderNumbersAreChecked) {
  test::TempDir dir;
  ASSERT_EQ(loadError(fileSpec("octomap", dir.write("ok.bt", bt("2", "0.1")))), "");
  for (const std::string res : {"1e300", "2e20", "1e-30"}) {
    const std::string path = dir.write("res.bt", bt("2", res));
    EXPECT_EQ(loadError(fileSpec("octomap", path)),
              path + ": line 4: res " + res +
                  " is outside what OctoMap's float coordinates hold (1e-20 to 1e20)");
  }
  const std::string path = dir.write("size.bt", bt("99999999999999999999999", "0.1"));
  EXPECT_EQ(loadError(fileSpec("octomap", path)),
            path + ": line 3: size must be a node count, got \"99999999999999999999999\"");
}

TEST(MalformedFiles, TetGenNodeIdsNearTwoToTheSixtyThird) {
  test::TempDir dir;
  // Numbered from 2^63 - 2: the third point's number would overflow.
  dir.write("big.node",
            "4 3 0 0\n9223372036854775806 0 0 0\n9223372036854775807 1 0 0\n"
            "-9223372036854775808 0 1 0\n-9223372036854775807 0 0 1\n");
  dir.write("big.ele", "1 4 0\n1 1 2 3 4\n");
  std::string e = loadError(fileSpec("tetmesh", dir.file("big.node")));
  EXPECT_EQ(e, dir.file("big.node") +
                   ": line 4: point number -9223372036854775808 overflows: points are numbered "
                   "from 9223372036854775806");
  // Numbered from -2^63 (fine), tetrahedra naming 2^63 - 1: id - first overflows.
  dir.write("neg.node",
            "4 3 0 0\n-9223372036854775808 0 0 0\n-9223372036854775807 1 0 0\n"
            "-9223372036854775806 0 1 0\n-9223372036854775805 0 0 1\n");
  dir.write("neg.ele",
            "1 4 0\n1 -9223372036854775808 9223372036854775807 -9223372036854775806 "
            "-9223372036854775805\n");
  e = loadError(fileSpec("tetmesh", dir.file("neg.ele")));
  EXPECT_EQ(e, dir.file("neg.ele") + ": line 2: node 9223372036854775807 is not in " +
                   dir.file("neg.node"));
  // The same numbering with ids in range loads.
  dir.write("neg.ele",
            "1 4 0\n1 -9223372036854775808 -9223372036854775807 -9223372036854775806 "
            "-9223372036854775805\n");
  EXPECT_EQ(loadError(fileSpec("tetmesh", dir.file("neg.ele"))), "");
  // Past the 64-bit range, and counts the file cannot hold.
  dir.write("wide.node", "1 3 0 0\n9223372036854775808 0 0 0\n");
  EXPECT_TRUE(
      has(loadError(fileSpec("tetmesh", dir.file("wide.node"))), "out of the integer range"));
  dir.write("many.node", "9223372036854775807 3 0 0\n1 0 0 0\n");
  EXPECT_TRUE(has(loadError(fileSpec("tetmesh", dir.file("many.node"))),
                  "the header says 9223372036854775807 points, only 1 line follows"));
}

const char* kTetNodes22 = "$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n";

TEST(MalformedFiles, GmshTagsAndCountsNearTwoToTheSixtyThird) {
  test::TempDir dir;
  const std::string format = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n";
  // A tag count of 2^63 - 1: 3 + ntags + nodes would overflow.
  std::string path =
      dir.write("tags.msh", format + kTetNodes22 +
                                "$Elements\n1\n1 4 9223372036854775807 1 2 3 4\n$EndElements\n");
  EXPECT_EQ(loadError(fileSpec("tetmesh", path)),
            path + ": line 13: the element says 9223372036854775807 tags, the line has 7 values");
  // Node ids near 2^63 are only keys: the mesh loads.
  path = dir.write("ids.msh", format +
                                  "$Nodes\n4\n9223372036854775807 0 0 0\n-9223372036854775808 1 0 "
                                  "0\n3 0 1 0\n4 0 0 1\n$EndNodes\n$Elements\n1\n1 4 0 "
                                  "9223372036854775807 -9223372036854775808 3 4\n$EndElements\n");
  EXPECT_EQ(loadError(fileSpec("tetmesh", path)), "");
  // Counts far beyond the file: refused before any allocation (4.1 reserved
  // numNodesInBlock tags: std::length_error).
  path = dir.write("nodes.msh", format + "$Nodes\n1000000000000000000\n1 0 0 0\n$EndNodes\n");
  EXPECT_TRUE(has(loadError(fileSpec("tetmesh", path)),
                  "line 5: unexpected end of file: the header says 1000000000000000000 nodes"));
  path = dir.write("nodes41.msh",
                   "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 1000000000000000000 1 "
                   "1000000000000000000\n3 1 0 1000000000000000000\n1\n0 0 0\n$EndNodes\n");
  EXPECT_TRUE(has(loadError(fileSpec("tetmesh", path)),
                  "line 6: unexpected end of file: the header says 1000000000000000000 nodes"))
      << loadError(fileSpec("tetmesh", path));
  path = dir.write("elements.msh", format + kTetNodes22 + "$Elements\n99999999999\n$EndElements\n");
  EXPECT_TRUE(has(loadError(fileSpec("tetmesh", path)), "99999999999 elements"));
}

TEST(MalformedFiles, VtkCountsBeyondTheFileAreRefusedBeforeAllocating) {
  test::TempDir dir;
  const std::string head = "# vtk DataFile Version 4.2\nx\nASCII\nDATASET UNSTRUCTURED_GRID\n";
  const std::string points = "POINTS 4 double\n0 0 0 1 0 0 0 1 0 0 0 1\n";
  // POINTS 1e18: reserve() threw std::length_error (an "internal error").
  std::string path = dir.write("points.vtk", head + "POINTS 1000000000000000000 double\n0 0 0\n");
  EXPECT_EQ(loadError(fileSpec("tetmesh", path)),
            path +
                ": line 5: unexpected end of file: the header says 1000000000000000000 points (3 "
                "values each), only 3 values follow");
  path = dir.write("cells.vtk", head + points + "CELLS 1 9223372036854775807\n4 0 1 2 3\n");
  EXPECT_TRUE(has(loadError(fileSpec("tetmesh", path)), "9223372036854775807")) << path;
  // A cell's point count of 2^63 - 1: n + 1 would overflow.
  path = dir.write("cell.vtk", head + points + "CELLS 1 5\n9223372036854775807 0 1 2 3\n");
  EXPECT_TRUE(has(loadError(fileSpec("tetmesh", path)), "overruns the CELLS size 5"))
      << loadError(fileSpec("tetmesh", path));
  path = dir.write("offsets.vtk",
                   head + points + "CELLS 1000000000000000000 4\nOFFSETS vtktypeint64\n0 4\n");
  EXPECT_TRUE(has(loadError(fileSpec("tetmesh", path)), "1000000000000000000 cell offsets"));
  path = dir.write("types.vtk",
                   head + points + "CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1000000000000000000\n10\n");
  EXPECT_TRUE(has(loadError(fileSpec("tetmesh", path)), "1000000000000000000 cell types"));
  path = dir.write("ok.vtk", head + points + "CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\n");
  EXPECT_EQ(loadError(fileSpec("tetmesh", path)), "");
}

// The loader itself holds every file's obstacle to 1e9 scene units (the
// fuzzer found a binary STL of 1e35 that loaded and then made the distance
// field throw std::invalid_argument, not an InputError): each type, read
// through loadObstacle as any library user would, is refused naming the file,
// and a transform that carries a near file far is refused the same way.
TEST(MalformedFiles, ObstaclesReachingPast1e9AreRefusedByTheLoader) {
  test::TempDir dir;
  // A tetrahedron of edge 1e35 as binary STL (normal, three corners, two
  // attribute bytes per facet).
  const float v[4][3] = {{0, 0, 0}, {1e35f, 0, 0}, {0, 1e35f, 0}, {0, 0, 1e35f}};
  const int faces[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  std::string stl = std::string(80, ' ') + le32(4);
  for (const auto& f : faces) {
    stl.append(12, '\0');
    for (int k : f) stl.append(reinterpret_cast<const char*>(v[k]), sizeof v[k]);
    stl.append(2, '\0');
  }
  const std::string far_stl = dir.write("far.stl", stl);
  const std::string far_ply =
      dir.write("far.ply", std::string(kPlyHeader) + "0 0 0\n2e9 0 0\n0 1 0\n0 0 1\n" +
                               "3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  const std::string far_node =
      dir.write("far.node", "4 3 0 0\n1 0 0 0\n2 2e9 0 0\n3 0 2e9 0\n4 0 0 2e9\n");
  dir.write("far.ele", "1 4 0\n1 1 2 3 4\n");
  for (const auto& [type, path] : std::vector<std::pair<std::string, std::string>>{
           {"mesh", far_stl}, {"mesh", far_ply}, {"tetmesh", far_node}}) {
    const std::string e = loadError(fileSpec(type, path));
    EXPECT_EQ(e.rfind(path + ": \"" + path + "\" (scaled and transformed) reaches ", 0), 0u) << e;
    EXPECT_TRUE(has(e, "every coordinate must be within 1e9 scene units")) << e;
  }
  // A unit tetrahedron loads; scaled by 1e10 it is refused under its key.
  const std::string near_ply = dir.write("near.ply", std::string(kPlyHeader) + kPlyBody);
  ObstacleSpec spec = fileSpec("mesh", near_ply);
  EXPECT_EQ(loadError(spec), "");
  spec.scene_file = "scene.json";
  spec.key = "obstacles[1]";
  spec.file()->scale = 1e10;
  const std::string e = loadError(spec);
  EXPECT_EQ(e.rfind("scene.json: obstacles[1]: ", 0), 0u) << e;
  EXPECT_TRUE(has(e, "reaches 1e+10 scene units")) << e;
}

// Obstacle kinds are a type: names and kinds map one to one (kOther has no
// scene name), and a spec whose kind and source disagree is refused with a
// message naming the key, never loaded as something else.
TEST(MalformedFiles, ObstacleKindAndSourceMustAgree) {
  for (ObstacleKind k : {ObstacleKind::kSphere, ObstacleKind::kMesh, ObstacleKind::kTetMesh,
                         ObstacleKind::kOctomap, ObstacleKind::kLabelmap}) {
    EXPECT_EQ(parseObstacleKind(kindName(k)), k);
    EXPECT_EQ(isFileKind(k), k != ObstacleKind::kSphere);
  }
  EXPECT_FALSE(parseObstacleKind("other").has_value());
  EXPECT_FALSE(parseObstacleKind("Mesh").has_value());
  ObstacleSpec mesh_without_file = ObstacleSpec::sphere(Eigen::Vector3d::Zero(), 1.0);
  mesh_without_file.kind = ObstacleKind::kMesh;
  mesh_without_file.scene_file = "scene.json";
  mesh_without_file.key = "obstacles[0]";
  EXPECT_EQ(loadError(mesh_without_file),
            "scene.json: obstacles[0].type: a mesh obstacle needs a file");
  ObstacleSpec sphere_with_file = ObstacleSpec::fromFile(ObstacleKind::kSphere, "ball.stl");
  sphere_with_file.scene_file = "scene.json";
  sphere_with_file.key = "obstacles[1]";
  EXPECT_EQ(loadError(sphere_with_file),
            "scene.json: obstacles[1].type: a sphere obstacle is not read from a file");
  EXPECT_EQ(loadObstacle(ObstacleSpec::sphere(Eigen::Vector3d(1, 2, 3), 2.0))->kind(),
            ObstacleKind::kSphere);
}

}  // namespace
}  // namespace cannula::geometry
