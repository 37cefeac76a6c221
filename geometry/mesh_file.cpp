#include "cannula/geometry/mesh_file.h"

#include <assimp/Importer.hpp>
#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <stdexcept>

#include "cannula/core/error.h"
#include "file_check.h"

namespace cannula::geometry {

namespace detail {

// Missing, a folder or unreadable: say which, before a reader guesses.
void checkReadable(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throwInputError(path, "", "no such file");
  if (std::filesystem::is_directory(path, ec)) throwInputError(path, "", "is a folder, not a file");
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throwInputError(path, "", std::string("cannot be read: ") + std::strerror(errno));
  std::fclose(f);
}

void checkSpecFile(const ObstacleSpec& spec) {
  if (spec.scene_file.empty()) return checkReadable(spec.file);
  try {
    checkReadable(spec.file);
  } catch (const InputError& e) {
    throwInputError(spec.scene_file, spec.key + ".file", e.what());
  }
}

}  // namespace detail

TriangleMesh readMeshFile(const std::string& path) {
  detail::checkReadable(path);
  Assimp::Importer importer;
  // Per-face normals (STL) keep JoinIdenticalVertices from welding facets:
  // drop every vertex component but positions first.
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS,
                              aiComponent_NORMALS | aiComponent_TANGENTS_AND_BITANGENTS |
                                  aiComponent_COLORS | aiComponent_TEXCOORDS |
                                  aiComponent_BONEWEIGHTS | aiComponent_ANIMATIONS |
                                  aiComponent_TEXTURES | aiComponent_LIGHTS |
                                  aiComponent_CAMERAS);
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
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

void transformMesh(TriangleMesh& mesh, double scale, const Eigen::Matrix4d& X_SF) {
  const Eigen::Matrix3d R = X_SF.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = X_SF.topRightCorner<3, 1>();
  for (Eigen::Vector3d& v : mesh.vertices) v = R * (scale * v) + t;
}

std::shared_ptr<MeshObstacle> loadMeshObstacle(const ObstacleSpec& spec) {
  detail::checkSpecFile(spec);
  TriangleMesh mesh = readMeshFile(spec.file);
  transformMesh(mesh, spec.file_scale, spec.transform);
  std::shared_ptr<MeshObstacle> obstacle;
  try {
    obstacle =
        std::make_shared<MeshObstacle>(mesh, MeshObstacleOptions{"mesh", true, spec.surface});
  } catch (const std::invalid_argument& e) {
    throwInputError(spec.file, "", std::string("degenerate mesh: ") + e.what());
  }
  if (obstacle->sign() == MeshSign::kWindingNumber)
    std::cerr << "cannula: warning: " << spec.file << ": " << obstacle->describe() << "\n";
  return obstacle;
}

}  // namespace cannula::geometry
