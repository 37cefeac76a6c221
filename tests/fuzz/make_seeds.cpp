// Writes the fuzz targets' seed corpora: `cannula_fuzz_seeds OUT` fills
// OUT/corpus/<target>/ for every target of fuzz_targets.h, and OUT/samples/
// with the sample obstacle files the scene seeds name (writeSampleFiles)
// and batch-mixed.json, a scene with every obstacle type that the sanitizer
// script plans with `cannula batch --threads 2`. Sources: the meshes the
// test suite writes (tests/geometry/mesh_test_util.h), the files in
// tests/data (VTK's own in tests/data/vtk/seeds), the scenes in assets/
// and tests/regression (obstacle files renamed to the samples), and the
// example scene with its spheres replaced by the samples. Deterministic; a
// few hundred kB in all.
#include <Eigen/Core>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz_targets.h"
#include "geometry/mesh_test_util.h"
#if CANNULA_WITH_ITK
#include "geometry/labelmap_itk_writer.h"
#endif

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string readAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void write(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

// Binary little-endian PLY (float vertices, uchar/int faces): the format
// real scanners write, which the ASCII writer of the tests does not cover.
void writeBinaryPly(const fs::path& path, const cannula::geometry::TriangleMesh& m) {
  std::ostringstream out;
  out << "ply\nformat binary_little_endian 1.0\ncomment fuzz seed\nelement vertex "
      << m.vertices.size() << "\nproperty float x\nproperty float y\nproperty float z\n"
      << "element face " << m.triangles.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& v : m.vertices)
    for (int i = 0; i < 3; ++i) {
      const float f = static_cast<float>(v[i]);
      out.write(reinterpret_cast<const char*>(&f), 4);
    }
  for (const auto& t : m.triangles) {
    const unsigned char n = 3;
    out.write(reinterpret_cast<const char*>(&n), 1);
    for (int k : t) {
      const std::int32_t i = k;
      out.write(reinterpret_cast<const char*>(&i), 4);
    }
  }
  write(path, out.str());
}

// A box as 6 quads: the importer's triangulation path.
void writeQuadObj(const fs::path& path) {
  write(path,
        "# unit cube, quads\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\n"
        "v 0 1 1\nf 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n");
}

const char* sampleFor(const std::string& type, std::size_t i) {
  static const char* meshes[] = {"sphere.stl", "sphere-binary.stl", "sphere.ply", "sphere.off",
                                 "sphere.obj"};
  static const char* tetmeshes[] = {"sphere.msh", "sphere-41.msh", "sphere.node", "sphere.vtk"};
  static const char* octrees[] = {"ball.bt", "ball.ot"};
  if (type == "mesh") return meshes[i % 5];
  if (type == "tetmesh") return tetmeshes[i % 4];
  return octrees[i % 2];
}

// Every file-backed obstacle renamed to a sample of its type.
json withSamples(json scene) {
  std::size_t i = 0;
  for (json& o : scene["obstacles"])
    if (o.contains("file")) o["file"] = sampleFor(o["type"].get<std::string>(), i++);
  return scene;
}

// The example's spheres replaced by samples of `types` (in turn), each
// placed and scaled by its transform onto the sphere it replaces.
json exampleWith(const json& example, const std::vector<std::string>& types) {
  json scene = example;
  std::size_t i = 0;
  for (json& o : scene["obstacles"]) {
    const std::string type = types[i % types.size()];
    if (type == "sphere") {
      ++i;
      continue;
    }
    const double r = o["radius"].get<double>();
    const json c = o["center"];
    json X = json::array({json::array({r, 0, 0, c[0]}), json::array({0, r, 0, c[1]}),
                          json::array({0, 0, r, c[2]}), json::array({0, 0, 0, 1})});
    o = json{{"type", type}, {"name", o["name"]}, {"file", sampleFor(type, i)}, {"transform", X}};
    ++i;
  }
  return scene;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  try {
    fs::path out = argv[1];
    const fs::path source = CANNULA_SOURCE_DIR;
    const fs::path samples = out / "samples";
    out /= "corpus";
    for (const std::string& t : cannula::fuzz::targetNames()) fs::create_directories(out / t);
    cannula::fuzz::writeSampleFiles(samples.string());
    using namespace cannula::test;
    namespace cf = cannula::fuzz;

    // Triangle meshes.
    const auto ico0 = icosphere(0, 1.0), ico1 = icosphere(1, 1.0);
    const auto box = boxMesh(Eigen::Vector3d::Zero(), Eigen::Vector3d(2.0, 1.0, 0.5));
    writeStl((out / "mesh_stl/ico0-ascii.stl").string(), ico0, false);
    writeStl((out / "mesh_stl/ico0-binary.stl").string(), ico0, true);
    writeStl((out / "mesh_stl/ico1-ascii.stl").string(), ico1, false);
    writeStl((out / "mesh_stl/box-binary.stl").string(), box, true);
    writePly((out / "mesh_ply/ico0-ascii.ply").string(), ico0);
    writePly((out / "mesh_ply/ico1-ascii.ply").string(), ico1);
    writeBinaryPly(out / "mesh_ply/ico0-binary.ply", ico0);
    writeBinaryPly(out / "mesh_ply/box-binary.ply", box);
    writeOff((out / "mesh_off/ico0.off").string(), ico0);
    writeOff((out / "mesh_off/ico1.off").string(), ico1);
    writeOff((out / "mesh_off/box.off").string(), box);
    writeObj((out / "mesh_obj/ico0.obj").string(), ico0);
    writeObj((out / "mesh_obj/ico1.obj").string(), ico1);
    writeQuadObj(out / "mesh_obj/cube-quads.obj");

    // Point clouds: the meshes' PLY files (their vertices are the points)
    // and XYZ text with comments, separators and extra columns.
    writePly((out / "points_ply/ico1-ascii.ply").string(), ico1);
    writeBinaryPly(out / "points_ply/ico0-binary.ply", ico0);
    write(out / "points_xyz/cloud.xyz",
          "# x y z nx ny nz\n0 0 0 0 0 1\n1.5,-2.25,3\n\n-7.125;8.5;+1e-3\r\n4 5 6 # last\n");

#if CANNULA_WITH_ITK
    // Label volumes written by ITK itself: two labels in a 6 x 5 x 4 grid,
    // anisotropic and oblique, as each format and pixel type ITK writes.
    {
      cannula::test::ItkVolume v;
      v.size[0] = 6, v.size[1] = 5, v.size[2] = 4;
      v.spacing[0] = 0.5, v.spacing[1] = 0.75, v.spacing[2] = 1.25;
      v.origin[0] = -1.0, v.origin[1] = 2.0, v.origin[2] = 0.5;
      const double c = 0.8, sn = 0.6;  // a rotation about z
      const double direction[9] = {c, -sn, 0, sn, c, 0, 0, 0, 1};
      std::copy(direction, direction + 9, v.direction);
      v.labels.assign(6 * 5 * 4, 0);
      for (int z = 1; z < 3; ++z)
        for (int y = 1; y < 4; ++y)
          for (int x = 1; x < 5; ++x) v.labels[(z * 5 + y) * 6 + x] = x < 3 ? 1 : 7;
      using cannula::test::ItkPixel;
      using cannula::test::writeItkVolume;
      writeItkVolume(v, (out / "labelmap_nii/two-labels-u8.nii").string(), ItkPixel::kUInt8);
      writeItkVolume(v, (out / "labelmap_nii/two-labels-i16.nii").string(), ItkPixel::kInt16);
      writeItkVolume(v, (out / "labelmap_niigz/two-labels.nii.gz").string(), ItkPixel::kUInt16);
      writeItkVolume(v, (out / "labelmap_nrrd/two-labels.nrrd").string(), ItkPixel::kUInt8);
      writeItkVolume(v, (out / "labelmap_mha/two-labels.mha").string(), ItkPixel::kInt16);
      writeItkVolume(v, (out / "labelmap_mha/two-labels-z.mha").string(), ItkPixel::kUInt8);
    }
#endif

    // Tetrahedral meshes: the real tools' output in tests/data and ours.
    const fs::path data = source / "tests/data/tetmesh";
    const auto tets = coneTetrahedra(ico0, Eigen::Vector3d::Zero());
    const auto cubes = cubeCellsTetrahedra({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}}, 0.5);
    write(out / "tetmesh_tetgen/tetgen-sphere.tetgen", readAll(data / "tetgen_sphere.node") +
                                                           cf::kTetGenSeparator +
                                                           readAll(data / "tetgen_sphere.ele"));
    write(
        out / "tetmesh_tetgen/cone.tetgen",
        readAll(samples / "sphere.node") + cf::kTetGenSeparator + readAll(samples / "sphere.ele"));
    writeTetGen((out / "tetmesh_tetgen/cubes").string(), cubes);
    write(out / "tetmesh_tetgen/cubes.tetgen", readAll(out / "tetmesh_tetgen/cubes.node") +
                                                   cf::kTetGenSeparator +
                                                   readAll(out / "tetmesh_tetgen/cubes.ele"));
    fs::remove(out / "tetmesh_tetgen/cubes.node");
    fs::remove(out / "tetmesh_tetgen/cubes.ele");
    fs::copy_file(data / "gmsh_sphere_22.msh", out / "tetmesh_msh/gmsh-sphere-22.msh",
                  fs::copy_options::overwrite_existing);
    fs::copy_file(data / "gmsh_sphere_41.msh", out / "tetmesh_msh/gmsh-sphere-41.msh",
                  fs::copy_options::overwrite_existing);
    writeMsh((out / "tetmesh_msh/cone-22.msh").string(), tets, "2.2");
    writeMsh((out / "tetmesh_msh/cubes-41.msh").string(), cubes, "4.1");
    writeVtk((out / "tetmesh_vtk/cone-42.vtk").string(), tets, false);
    writeVtk((out / "tetmesh_vtk/cubes-51.vtk").string(), cubes, true);

    // VTK files written by VTK 9.1 itself (tests/data/vtk/seeds): surfaces
    // for the mesh targets, tetrahedral grids for the tetmesh ones.
    for (const auto& e : fs::directory_iterator(source / "tests/data/vtk/seeds")) {
      const std::string name = e.path().filename().string();
      const std::string ext = e.path().extension().string();
      const bool grid = name.rfind("tets", 0) == 0;
      const std::string target = ext == ".vtp"   ? "mesh_vtp"
                                 : ext == ".vtu" ? "tetmesh_vtu"
                                 : grid          ? "tetmesh_vtk"
                                                 : "mesh_vtk";
      fs::copy_file(e.path(), out / target / ("vtk-" + name), fs::copy_options::overwrite_existing);
    }

    // Octrees (written by the OctoMap API in writeSampleFiles).
    fs::copy_file(samples / "ball.bt", out / "octree_bt/ball.bt",
                  fs::copy_options::overwrite_existing);
    fs::copy_file(samples / "ball.ot", out / "octree_ot/ball.ot",
                  fs::copy_options::overwrite_existing);

    // Scenes.
    const json example = json::parse(readAll(source / "assets/example/example.json"));
    std::vector<std::pair<std::string, json>> scenes = {{"example.json", example}};
    for (const char* f : {"tests/regression/paper-a.json", "tests/regression/paper-b.json",
                          "assets/anatomy/brain-deep-targets.json", "assets/anatomy/skull-ct.json"})
      scenes.emplace_back(fs::path(f).filename().string(),
                          withSamples(json::parse(readAll(source / f))));
    scenes.emplace_back("example-meshes.json", exampleWith(example, {"mesh"}));
    scenes.emplace_back("example-tetmeshes.json", exampleWith(example, {"tetmesh"}));
    scenes.emplace_back("example-octrees.json", exampleWith(example, {"octomap"}));
    const json mixed = exampleWith(example, {"mesh", "tetmesh", "octomap", "sphere"});
    scenes.emplace_back("example-mixed.json", mixed);
    for (const auto& [name, scene] : scenes) {
      write(out / "scene_parse" / name, scene.dump(2) + "\n");
      write(out / "scene_plan" / name, scene.dump(2) + "\n");
    }
    json batch = mixed;
    batch["name"] = "batch-mixed";
    batch.erase("target");
    write(samples / "batch-mixed.json", batch.dump(2) + "\n");
    std::printf("fuzz seeds written to %s\n", out.string().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cannula_fuzz_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
