// Private to the geometry layer: the ITK reader of label volumes, behind an
// interface free of ITK and Eigen types (see labelmap_itk.cpp for why).
#pragma once

#include <cstdint>
#include <functional>
#include <string>

namespace cannula::geometry::detail {

/// What readLabelVolumeWithItk's answer starts with; the labels follow, one
/// std::int32_t per voxel, index x fastest.
struct LabelVolumeHeader {
  std::int32_t size[3];
  double spacing[3];
  double origin[3];     ///< LPS, the file's units
  double direction[9];  ///< row-major; columns are the index axes in LPS
};

/// Reads `path` with ITK (NIfTI, NRRD or MetaImage, recognised by content)
/// into a LabelVolumeHeader followed by the labels. Every problem with the
/// file is reported through `fail`, which must throw (not a supported
/// format, not 3D, several components, a label that is not a 32-bit
/// integer, more than 2^30 voxels, whatever ITK cannot read).
std::string readLabelVolumeWithItk(const std::string& path,
                                   const std::function<void(const std::string&)>& fail);

}  // namespace cannula::geometry::detail
