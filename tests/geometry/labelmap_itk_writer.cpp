#include "labelmap_itk_writer.h"

#include "itk_headers.h"  // geometry/: every ITK header, clang included

namespace cannula::test {
namespace {

itk::ImageIOBase::Pointer ioFor(const std::string& path) {
  if (path.find(".nrrd") != std::string::npos) return itk::NrrdImageIO::New().GetPointer();
  if (path.find(".nii") != std::string::npos) return itk::NiftiImageIO::New().GetPointer();
  return itk::MetaImageIO::New().GetPointer();
}

template <typename Image>
void writeImage(Image* image, const std::string& path) {
  using Writer = itk::ImageFileWriter<Image>;
  typename Writer::Pointer writer = Writer::New();
  writer->SetImageIO(ioFor(path));
  writer->SetFileName(path);
  writer->SetInput(image);
  const bool gz = path.size() > 3 && path.compare(path.size() - 3, 3, ".gz") == 0;
  writer->SetUseCompression(gz || path.find(".nrrd") != std::string::npos ||
                            path.find("-z.mha") != std::string::npos);
  writer->Update();
}

template <typename Pixel>
void writeAs(const ItkVolume& v, const std::string& path, double offset) {
  using Image = itk::Image<Pixel, 3>;
  typename Image::Pointer image = Image::New();
  typename Image::SizeType size;
  for (int a = 0; a < 3; ++a) size[a] = static_cast<itk::SizeValueType>(v.size[a]);
  image->SetRegions(typename Image::RegionType(size));
  image->Allocate();
  typename Image::SpacingType spacing;
  typename Image::PointType origin;
  typename Image::DirectionType direction;
  for (int a = 0; a < 3; ++a) {
    spacing[a] = v.spacing[a];
    origin[a] = v.origin[a];
    for (int b = 0; b < 3; ++b) direction(a, b) = v.direction[3 * a + b];
  }
  image->SetSpacing(spacing);
  image->SetOrigin(origin);
  image->SetDirection(direction);
  Pixel* buffer = image->GetBufferPointer();
  for (std::size_t i = 0; i < v.labels.size(); ++i)
    buffer[i] = static_cast<Pixel>(v.labels[i] + offset);
  writeImage(image.GetPointer(), path);
}

}  // namespace

void writeItkVolume(const ItkVolume& v, const std::string& path, ItkPixel pixel, double offset) {
  switch (pixel) {
    case ItkPixel::kUInt8:
      return writeAs<std::uint8_t>(v, path, offset);
    case ItkPixel::kUInt16:
      return writeAs<std::uint16_t>(v, path, offset);
    case ItkPixel::kInt16:
      return writeAs<std::int16_t>(v, path, offset);
    case ItkPixel::kFloat:
      return writeAs<float>(v, path, offset);
  }
}

void writeItk2d(const std::string& path) {
  using Image = itk::Image<std::uint8_t, 2>;
  Image::Pointer image = Image::New();
  Image::SizeType size;
  size[0] = 4;
  size[1] = 3;
  image->SetRegions(Image::RegionType(size));
  image->Allocate();
  image->FillBuffer(1);
  writeImage(image.GetPointer(), path);
}

void writeItkTwoComponents(const std::string& path) {
  using Pixel = itk::Vector<std::uint8_t, 2>;
  using Image = itk::Image<Pixel, 3>;
  Image::Pointer image = Image::New();
  Image::SizeType size;
  size.Fill(3);
  image->SetRegions(Image::RegionType(size));
  image->Allocate();
  image->FillBuffer(Pixel(1));
  writeImage(image.GetPointer(), path);
}

}  // namespace cannula::test
