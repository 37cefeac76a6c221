// Label volumes read in an isolated child (labelmap_itk.cpp does the
// reading) and decoded here.
#include <Eigen/LU>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <sstream>

#include "cannula/core/error.h"
#include "cannula/geometry/labelmap_obstacle.h"
#include "file_check.h"
#include "labelmap_itk.h"
#include "labelmap_reads.h"
#include "safe_import.h"

namespace cannula::geometry {
namespace {

std::atomic<std::size_t> reads{0};

}  // namespace

std::size_t detail::labelVolumeReads() { return reads.load(); }

LabelVolume readLabelVolume(const ObstacleSpec& spec) {
  ++reads;
  const std::string& path = spec.path();
  const std::string file_key = spec.key + ".file";
  auto fail = [&](const std::string& what) {
    if (spec.scene_file.empty()) throwInputError(path, "", what);
    throwInputError(spec.scene_file, file_key, path + ": " + what);
  };
  detail::checkSpecFile(spec);
  std::uint64_t size = 0;
  detail::unreadableReason(path, size);
  detail::IsolationLimits limits;
  // The image as read (8 bytes a voxel at most) and the answer (4), for a
  // volume whose compressed file may be a thousand times smaller.
  limits.memory_bytes = (std::uint64_t{2} << 30) + 1024 * std::min<std::uint64_t>(size, 1ull << 32);
  const std::string bytes = detail::runIsolated(
      path, "cannot read the label volume",
      [&] { return detail::readLabelVolumeWithItk(path, fail); }, limits);

  detail::LabelVolumeHeader h{};
  if (bytes.size() < sizeof h) fail("the reader's answer is short");
  std::memcpy(&h, bytes.data(), sizeof h);
  LabelVolume v;
  for (int a = 0; a < 3; ++a) {
    v.size[a] = h.size[a];
    v.spacing[a] = h.spacing[a];
    v.origin[a] = h.origin[a];
    for (int b = 0; b < 3; ++b) v.direction(a, b) = h.direction[3 * a + b];
  }
  if (v.size[0] <= 0 || v.size[1] <= 0 || v.size[2] <= 0 ||
      bytes.size() != sizeof h + v.voxelCount() * sizeof(std::int32_t))
    fail("the reader's answer does not match the volume's size");
  for (int a = 0; a < 3; ++a)
    if (!(std::isfinite(v.spacing[a]) && v.spacing[a] > 0.0)) {
      std::ostringstream what;
      what << "the spacing along index axis " << a << " is " << v.spacing[a]
           << ", not a positive number";
      fail(what.str());
    }
  if (!v.origin.allFinite()) fail("the origin is not finite");
  const double det = v.direction.determinant();
  if (!(v.direction.allFinite() && std::abs(det) > 1e-6))
    fail("the direction matrix is singular or not finite");
  v.labels.resize(v.voxelCount());
  std::memcpy(v.labels.data(), bytes.data() + sizeof h, v.labels.size() * sizeof(std::int32_t));
  return v;
}

}  // namespace cannula::geometry
