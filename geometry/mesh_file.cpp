#include "cannula/geometry/mesh_file.h"

#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <iostream>
#include <stdexcept>

#include "cannula/core/error.h"
#include "file_check.h"
#include "safe_import.h"
#include "vtk_file.h"

namespace cannula::geometry {

namespace {

constexpr const char* kOutOfMemory =
    "out of memory: the file asks for more than its import may take (corrupt counts or sizes?)";

// The import proper, run in a child process by readMeshFile.
TriangleMesh importMesh(const std::string& path) {
  Assimp::Importer importer;
  // Per-face normals (STL) keep JoinIdenticalVertices from welding facets:
  // drop every vertex component but positions first.
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS,
                              aiComponent_NORMALS | aiComponent_TANGENTS_AND_BITANGENTS |
                                  aiComponent_COLORS | aiComponent_TEXCOORDS |
                                  aiComponent_BONEWEIGHTS | aiComponent_ANIMATIONS |
                                  aiComponent_TEXTURES | aiComponent_LIGHTS | aiComponent_CAMERAS);
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                              aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  // No aiProcess_FindDegenerates: it drops triangles under an absolute area
  // (AI_CONFIG_PP_FD_CHECKAREA, 1e-6 file units squared), which opens closed
  // meshes and depends on the file's units; MeshObstacle keeps every
  // triangle with three distinct vertices (see its class comment).
  const unsigned flags = aiProcess_RemoveComponent | aiProcess_JoinIdenticalVertices |
                         aiProcess_Triangulate | aiProcess_SortByPType |
                         aiProcess_PreTransformVertices | aiProcess_ValidateDataStructure;
  const aiScene* scene = importer.ReadFile(path, flags);
  if (!scene) {
    std::string why = importer.GetErrorString();
    if (why.empty()) why = "unknown error";
    // assimp's message for a count or size it could not allocate.
    if (why.find("bad_alloc") != std::string::npos) why = kOutOfMemory;
    throwInputError(path, "", "cannot read the mesh: " + why);
  }
  TriangleMesh mesh;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* am = scene->mMeshes[m];
    const int base = static_cast<int>(mesh.vertices.size());
    for (unsigned v = 0; v < am->mNumVertices; ++v) {
      const aiVector3D& p = am->mVertices[v];
      const Eigen::Vector3d q(p.x, p.y, p.z);
      if (!q.allFinite())
        throwInputError(path, "vertex " + std::to_string(mesh.vertices.size()),
                        "coordinate is not a finite number");
      mesh.vertices.push_back(q);
    }
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines
      mesh.triangles.push_back({base + static_cast<int>(face.mIndices[0]),
                                base + static_cast<int>(face.mIndices[1]),
                                base + static_cast<int>(face.mIndices[2])});
    }
  }
  if (mesh.triangles.empty()) throwInputError(path, "", "the mesh has no triangles");
  return mesh;
}

// The child's answer: vertex and triangle counts, then the raw arrays.
std::string packMesh(const TriangleMesh& mesh) {
  const std::uint64_t counts[2] = {mesh.vertices.size(), mesh.triangles.size()};
  const std::size_t vertex_bytes = mesh.vertices.size() * 3 * sizeof(double);
  const std::size_t triangle_bytes = mesh.triangles.size() * 3 * sizeof(int);
  std::string bytes(sizeof counts + vertex_bytes + triangle_bytes, '\0');
  char* out = &bytes[0];
  std::memcpy(out, counts, sizeof counts);
  out += sizeof counts;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    std::memcpy(out, v.data(), 3 * sizeof(double));
    out += 3 * sizeof(double);
  }
  if (triangle_bytes > 0) std::memcpy(out, mesh.triangles.data(), triangle_bytes);
  return bytes;
}

TriangleMesh unpackMesh(const std::string& bytes, const std::string& path) {
  std::uint64_t counts[2] = {0, 0};
  if (bytes.size() >= sizeof counts) std::memcpy(counts, bytes.data(), sizeof counts);
  const std::uint64_t nv = counts[0], nt = counts[1];
  const bool consistent =
      bytes.size() >= sizeof counts && nv <= bytes.size() && nt <= bytes.size() &&
      bytes.size() == sizeof counts + nv * 3 * sizeof(double) + nt * 3 * sizeof(int);
  if (!consistent)
    throwInputError(path, "", "cannot read the mesh: the importer's answer is garbled");
  TriangleMesh mesh;
  mesh.vertices.resize(nv);
  mesh.triangles.resize(nt);
  const char* in = bytes.data() + sizeof counts;
  for (Eigen::Vector3d& v : mesh.vertices) {
    std::memcpy(v.data(), in, 3 * sizeof(double));
    in += 3 * sizeof(double);
  }
  if (nt > 0) std::memcpy(mesh.triangles.data(), in, nt * 3 * sizeof(int));
  for (const auto& t : mesh.triangles)
    for (int k : t)
      if (k < 0 || static_cast<std::uint64_t>(k) >= nv)
        throwInputError(path, "", "cannot read the mesh: the importer's answer is garbled");
  return mesh;
}

// .vtk and .vtp surfaces, and .vtu grids (refused with a pointer to tetmesh).
bool isVtkExtension(const std::string& path) {
  const auto dot = path.find_last_of('.');
  const auto slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return false;
  std::string ext = path.substr(dot + 1);
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == "vtk" || ext == "vtp" || ext == "vtu";
}

}  // namespace

// assimp is not trusted with the process: a malformed file can make it abort
// (ai_assert), crash or allocate without bound. The header counts are
// checked against the file's size first, then the import runs in a forked
// child that sends the vertices and triangles back (safe_import.h).
// VTK files are read by our own bounded code (vtk_file.h), in this process.
TriangleMesh readMeshFile(const std::string& path) {
  const std::uint64_t size = detail::checkReadable(path);
  if (isVtkExtension(path)) return detail::vtkSurface(detail::readVtkFile(path), path);
  detail::checkMeshHeader(path, size);
  // assimp takes some 12 times a binary STL's size (300 MB for 500k
  // triangles); zipped formats expand more. Beyond this a malformed count
  // (a PLY list of 2^32 values) fails fast instead of filling the memory.
  detail::IsolationLimits limits;
  limits.memory_bytes = (std::uint64_t{2} << 30) + 64 * std::min<std::uint64_t>(size, 1ull << 40);
  const auto import = [&] { return packMesh(importMesh(path)); };
  return unpackMesh(detail::runIsolated(path, "cannot read the mesh", import, limits), path);
}

void transformMesh(TriangleMesh& mesh, double scale, const Eigen::Matrix4d& X_SF) {
  const Eigen::Matrix3d R = X_SF.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = X_SF.topRightCorner<3, 1>();
  for (Eigen::Vector3d& v : mesh.vertices) v = R * (scale * v) + t;
}

namespace {

// The cache key of a mesh obstacle: its file's bytes and everything the
// constructor is given, under the entry format's tag (in serialize()).
std::string meshCacheKey(const std::string& bytes, const FileSource& file) {
  std::uint64_t h = hashBytes(bytes.data(), bytes.size(), 0x6d657368u);
  h = hashBytes(&file.scale, sizeof file.scale, h);
  h = hashBytes(file.transform.data(), 16 * sizeof(double), h);
  const std::uint8_t flags[2] = {static_cast<std::uint8_t>(file.surface), 1 /* orient outward */};
  h = hashBytes(flags, sizeof flags, h);
  if (file.cap) {  // hashed only when set: the keys of uncapped meshes stay as they were
    constexpr char kCap[] = "cap";
    h = hashBytes(kCap, sizeof kCap, h);
  }
  return hexKey(h);
}

}  // namespace

std::shared_ptr<MeshObstacle> loadMeshObstacle(const ObstacleSpec& spec, const DiskCache* cache) {
  detail::checkSpecFile(spec);
  const FileSource& file = detail::fileOf(spec);
  std::shared_ptr<MeshObstacle> obstacle;
  std::string key;
  if (cache != nullptr && cache->enabled()) {
    detail::checkReadable(file.path);
    key = meshCacheKey(detail::readRegularFile(file.path), file);
    if (const auto bytes = cache->map(key, kMeshCacheKind)) {
      obstacle = MeshObstacle::deserialize(bytes->data(), bytes->size());
      if (obstacle == nullptr) cache->remove(key, kMeshCacheKind);  // stale or corrupt
    }
  }
  if (obstacle == nullptr) {
    TriangleMesh mesh = readMeshFile(file.path);
    transformMesh(mesh, file.scale, file.transform);
    try {
      obstacle = std::make_shared<MeshObstacle>(
          mesh, MeshObstacleOptions{ObstacleKind::kMesh, true, file.surface, file.cap});
    } catch (const std::invalid_argument& e) {
      throwInputError(file.path, "", std::string("degenerate mesh: ") + e.what());
    }
    if (!key.empty()) cache->write(key, kMeshCacheKind, obstacle->serialize());
  }
  if (obstacle->sign() == MeshSign::kWindingNumber)
    std::cerr << "cannula: warning: " << file.path << ": " << obstacle->describe() << "\n";
  else if (file.cap && obstacle->topology().holes > 0)  // "cap": what was closed, and how
    std::cerr << "cannula: note: " << file.path << ": " << obstacle->describe() << "\n";
  return obstacle;
}

}  // namespace cannula::geometry
