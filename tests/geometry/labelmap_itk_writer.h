// Writing label volumes with ITK for the labelmap tests, behind an interface
// free of ITK and Eigen types: ITK's headers bring their own Eigen under the
// same include guards, so they stay out of files using cannula's headers.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace cannula::test {

struct ItkVolume {
  int size[3] = {0, 0, 0};
  double spacing[3] = {1, 1, 1};
  double origin[3] = {0, 0, 0};
  double direction[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};  ///< row-major, LPS
  std::vector<std::int32_t> labels;                   ///< x fastest
};

enum class ItkPixel { kUInt8, kUInt16, kInt16, kFloat };

/// Writes `v` with itk::ImageFileWriter, the format by the path's extension
/// (.nrrd and .seg.nrrd gzip-compressed, .nii.gz compressed, .nii, .mha;
/// -z.mha compressed),
/// each label plus `offset` as the pixel type. Throws on failure.
void writeItkVolume(const ItkVolume& v, const std::string& path, ItkPixel pixel,
                    double offset = 0.0);
/// A 4 x 3 image of ones (2-dimensional).
void writeItk2d(const std::string& path);
/// A 3 x 3 x 3 image of two components per voxel.
void writeItkTwoComponents(const std::string& path);

}  // namespace cannula::test
