// The label volume reader of a build without ITK. Debian's ITK 5.2 headers
// accept GCC and, through itk_headers.h, clang only, so a build with another
// compiler has no labelmap obstacles: each one is refused, naming its file
// and key, with this reason. GCC and clang builds read them with ITK
// (labelmap_itk.cpp).
#include "labelmap_itk.h"

namespace cannula::geometry::detail {

std::string readLabelVolumeWithItk(const std::string& /*path*/,
                                   const std::function<void(const std::string&)>& fail) {
  fail(
      "this build of cannula reads no label volumes: it was compiled without ITK (Debian's ITK "
      "5.2 headers accept GCC and clang only; build with one of them)");
  return {};
}

}  // namespace cannula::geometry::detail
