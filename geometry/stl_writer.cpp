#include "cannula/geometry/stl_writer.h"

#include <Eigen/Geometry>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "cannula/core/bytes.h"

namespace cannula::geometry {

std::string binaryStl(const std::vector<const TriangleMesh*>& parts, const std::string& header) {
  if (header.compare(0, 5, "solid") == 0)
    throw std::invalid_argument("binaryStl: a header starting with \"solid\" reads as ASCII STL");
  std::size_t count = 0;
  for (const TriangleMesh* part : parts) count += part->triangles.size();
  if (count > std::numeric_limits<std::uint32_t>::max())
    throw std::invalid_argument("binaryStl: more triangles than a binary STL can count");
  std::string s = header.substr(0, 80);
  s.resize(80, ' ');
  s.reserve(84 + 50 * count);
  appendU32LE(s, static_cast<std::uint32_t>(count));
  for (const TriangleMesh* part : parts) {
    for (const auto& t : part->triangles) {
      const Eigen::Vector3d &a = part->vertices[t[0]], &b = part->vertices[t[1]],
                            &c = part->vertices[t[2]];
      Eigen::Vector3d n = (b - a).cross(c - a);
      if (n.norm() > 0.0) n.normalize();
      for (int k = 0; k < 3; ++k) appendF32LE(s, n[k]);
      for (const Eigen::Vector3d* p : {&a, &b, &c})
        for (int k = 0; k < 3; ++k) appendF32LE(s, (*p)[k]);
      s += std::string(2, '\0');
    }
  }
  return s;
}

std::string binaryStl(const TriangleMesh& mesh, const std::string& header) {
  return binaryStl(std::vector<const TriangleMesh*>{&mesh}, header);
}

}  // namespace cannula::geometry
