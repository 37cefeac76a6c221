// The fuzz targets' entry functions: one per input path of cannula (scene
// text, each mesh, tetmesh and octree reader). Shared by the libFuzzer
// executables (fuzz_main.cpp, clang, -fsanitize=fuzzer) and the regression
// runner of the normal build (regression_main.cpp), so a crasher replays
// through exactly the code that found it. See docs/robustness.md.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace cannula::fuzz {

/// What one input did.
enum class Outcome {
  kAccepted,        ///< read (and exercised) without error
  kInputError,      ///< rejected with cannula::InputError
  kOtherException,  ///< any other exception escaped: bad input must be an InputError
};

struct Result {
  Outcome outcome = Outcome::kAccepted;
  std::string message;  ///< what() of the exception, with its type for other exceptions
};

/// Every target name, in a fixed order: scene_parse, scene_plan, mesh_stl,
/// mesh_ply, mesh_off, mesh_obj, mesh_vtk, mesh_vtp, tetmesh_tetgen,
/// tetmesh_msh, tetmesh_vtk, tetmesh_vtu, octree_bt, octree_ot.
const std::vector<std::string>& targetNames();

/// Whether `name` is one of targetNames().
bool isTarget(const std::string& name);

/// The .node/.ele pair of tetmesh_tetgen comes as one input: the .node text,
/// this line, then the .ele text (no line: the .ele file is empty).
constexpr const char* kTetGenSeparator = "\n#---- ele ----\n";

/// Feeds one input to target `name` (which must be a target): the bytes are
/// written to a file of the target's extension in this process's scratch
/// folder (scene targets: scene.json beside the sample obstacle files of
/// writeSampleFiles) and read as cannula reads a user's file; whatever loads
/// is queried (signed distances, a small distance field; scene_plan builds
/// the problem and plans one target with capped restarts). Exceptions are
/// caught and returned; crashes, hangs and sanitizer reports are not.
Result runInput(const std::string& name, const std::uint8_t* data, std::size_t size);

/// Empty when `r` is acceptable: accepted, or an InputError whose message is
/// one non-empty line naming a file of the scratch folder (the contract's
/// "one line naming the file"). Otherwise what is wrong.
std::string verdict(const Result& r);

/// The scratch folder (created on first use under TMPDIR, removed at exit).
const std::string& scratchFolder();

/// Writes the small obstacle files the scene seeds refer to into `folder`:
/// a unit icosphere as sphere.stl (ASCII), sphere-binary.stl, sphere.ply,
/// sphere.off, sphere.obj; its cone tetrahedralisation as sphere.msh (Gmsh
/// 2.2), sphere-41.msh, sphere.node/.ele, sphere.vtk; a voxel ball of radius
/// 1 as ball.bt and ball.ot (through the OctoMap API). All in file units
/// about the origin, radius 1.
void writeSampleFiles(const std::string& folder);

}  // namespace cannula::fuzz
