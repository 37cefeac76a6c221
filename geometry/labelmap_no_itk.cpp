// The label volume reader of a build without ITK. Debian's ITK 5.2 headers
// accept GCC only (itk_compiler_detection.h stops any other compiler with
// "Unsupported compiler"), so a clang build, such as scripts/fuzz.sh's, has
// no labelmap obstacles: each one is refused, naming its file and key, with
// this reason. The GCC build, which users and CI run, reads them with ITK
// (labelmap_itk.cpp).
#include "labelmap_itk.h"

namespace cannula::geometry::detail {

std::string readLabelVolumeWithItk(const std::string& /*path*/,
                                   const std::function<void(const std::string&)>& fail) {
  fail(
      "this build of cannula reads no label volumes: it was compiled without ITK (Debian's ITK "
      "5.2 headers accept GCC only; build with GCC)");
  return {};
}

}  // namespace cannula::geometry::detail
