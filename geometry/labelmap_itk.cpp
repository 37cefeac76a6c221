// Reading label volumes through ITK: the only file that includes ITK's
// headers (they cost seconds of compile time each). No Eigen here: ITK's
// headers bring their own copy of Eigen under the same include guards, so
// a file mixing them with cannula's headers would compile cannula's Eigen
// types against another Eigen version than the rest of the program.
#include "labelmap_itk.h"

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>
#include <sstream>
#include <vector>

#include "itk_headers.h"

namespace cannula::geometry::detail {
namespace {

constexpr std::uint64_t kMaxVoxels = std::uint64_t{1} << 30;

std::string oneLine(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  std::replace(s.begin(), s.end(), '\r', ' ');
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

template <typename Pixel>
itk::SmartPointer<itk::Image<Pixel, 3>> readImage(itk::ImageIOBase* io, const std::string& path) {
  using Reader = itk::ImageFileReader<itk::Image<Pixel, 3>>;
  typename Reader::Pointer reader = Reader::New();
  reader->SetImageIO(io);
  reader->SetFileName(path);
  reader->Update();
  return reader->GetOutput();
}

// ITK's NIfTI reader takes a gzip stream that ends early for a shorter
// one, without error (the rest of the voxels stay as allocated), so a
// gzip-compressed file is first read to its end with zlib, which checks
// the stream's length and CRC: "" when whole, else why not.
std::string gzipProblem(const std::string& path) {
  unsigned char magic[2] = {0, 0};
  if (std::FILE* f = std::fopen(path.c_str(), "rb")) {
    const std::size_t n = std::fread(magic, 1, 2, f);
    std::fclose(f);
    if (n != 2) return "";
  }
  if (magic[0] != 0x1f || magic[1] != 0x8b) return "";
  gzFile gz = gzopen(path.c_str(), "rb");
  if (gz == nullptr) return "cannot be opened";
  std::vector<char> buffer(1 << 16);
  int n = 0;
  while ((n = gzread(gz, buffer.data(), static_cast<unsigned>(buffer.size()))) > 0) {
  }
  int code = Z_OK;
  const char* message = gzerror(gz, &code);
  std::string why;
  if (n < 0 || (code != Z_OK && code != Z_STREAM_END))
    why = std::string("its gzip stream is corrupt or truncated (") +
          (message && *message ? message : "zlib error") + ")";
  gzclose(gz);
  return why;
}

std::string readHead(const std::string& path, std::size_t n) {
  std::string head(n, '\0');
  std::size_t got = 0;
  if (std::FILE* f = std::fopen(path.c_str(), "rb")) {
    got = std::fread(&head[0], 1, n, f);
    std::fclose(f);
  }
  head.resize(got);
  return head;
}

std::uint64_t fileSize(const std::string& path) {
  std::uint64_t size = 0;
  if (std::FILE* f = std::fopen(path.c_str(), "rb")) {
    if (std::fseek(f, 0, SEEK_END) == 0) size = static_cast<std::uint64_t>(std::ftell(f));
    std::fclose(f);
  }
  return size;
}

// Where the voxels of an uncompressed single-file volume start, when the
// header says (ITK's NIfTI and MetaImage readers take a file that ends
// before its voxels do, without error): NIfTI-1 and -2 (.nii) by their
// vox_offset, MetaImage (.mha) with its data in the same file
// (ElementDataFile = LOCAL) and not compressed, just after that line.
// Nothing for others (NRRD's reader checks, gzip is checked by zlib).
std::optional<std::uint64_t> rawDataOffset(const std::string& path) {
  const std::string head = readHead(path, 1 << 16);
  if (head.size() >= 348) {
    std::int32_t sizeof_hdr = 0;
    std::memcpy(&sizeof_hdr, head.data(), 4);
    const bool swapped = sizeof_hdr != 348 && sizeof_hdr != 540;
    auto swap4 = [](std::uint32_t x) {
      return (x >> 24) | ((x >> 8) & 0xff00u) | ((x << 8) & 0xff0000u) | (x << 24);
    };
    if (swapped)
      sizeof_hdr = static_cast<std::int32_t>(swap4(static_cast<std::uint32_t>(sizeof_hdr)));
    if (sizeof_hdr == 348 && head.compare(344, 4, std::string("n+1\0", 4)) == 0) {
      std::uint32_t bits = 0;
      std::memcpy(&bits, head.data() + 108, 4);
      if (swapped) bits = swap4(bits);
      float offset = 0;
      std::memcpy(&offset, &bits, 4);
      if (std::isfinite(offset) && offset >= 0) return static_cast<std::uint64_t>(offset);
      return std::nullopt;
    }
    if (sizeof_hdr == 540 && head.size() >= 176 &&
        head.compare(4, 4, std::string("n+2\0", 4)) == 0) {
      std::int64_t offset = 0;
      std::memcpy(&offset, head.data() + 168, 8);
      if (swapped) {
        std::uint64_t x = static_cast<std::uint64_t>(offset), y = 0;
        for (int k = 0; k < 8; ++k) y = (y << 8) | ((x >> (8 * k)) & 0xffu);
        offset = static_cast<std::int64_t>(y);
      }
      if (offset >= 0) return static_cast<std::uint64_t>(offset);
      return std::nullopt;
    }
  }
  // MetaImage: "Key = Value" lines, ElementDataFile last.
  std::size_t pos = 0;
  bool compressed = false;
  while (pos < head.size()) {
    const std::size_t end = head.find('\n', pos);
    if (end == std::string::npos) break;
    std::string line = head.substr(pos, end - pos);
    pos = end + 1;
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos) return std::nullopt;
    auto trim = [](std::string t) {
      const std::size_t a = t.find_first_not_of(" \t\r"), b = t.find_last_not_of(" \t\r");
      return a == std::string::npos ? std::string() : t.substr(a, b - a + 1);
    };
    const std::string key = trim(line.substr(0, eq)), value = trim(line.substr(eq + 1));
    if (key == "CompressedData" && (value == "True" || value == "true")) compressed = true;
    if (key == "ElementDataFile") {
      if (value != "LOCAL" || compressed) return std::nullopt;
      return pos;
    }
  }
  return std::nullopt;
}

}  // namespace

std::string readLabelVolumeWithItk(const std::string& path,
                                   const std::function<void(const std::string&)>& fail) {
  itk::ImageIOBase::Pointer io;
  for (itk::ImageIOBase::Pointer candidate : {itk::ImageIOBase::Pointer(itk::NiftiImageIO::New()),
                                              itk::ImageIOBase::Pointer(itk::NrrdImageIO::New()),
                                              itk::ImageIOBase::Pointer(itk::MetaImageIO::New())})
    if (candidate->CanReadFile(path.c_str())) {
      io = candidate;
      break;
    }
  if (!io)
    fail("not a NIfTI (.nii, .nii.gz), NRRD (.nrrd, .seg.nrrd) or MetaImage (.mha, .mhd) file");
  if (const std::string why = gzipProblem(path); !why.empty()) fail(why);
  try {
    io->SetFileName(path);
    io->ReadImageInformation();
    const unsigned dims = io->GetNumberOfDimensions();
    if (dims != 3)
      fail("a 3-dimensional label volume is expected, the file has " + std::to_string(dims) +
           " dimensions");
    if (io->GetNumberOfComponents() != 1)
      fail("one label per voxel is expected, the file has " +
           std::to_string(io->GetNumberOfComponents()) + " components per voxel");
    std::uint64_t voxels = 1;
    for (unsigned a = 0; a < 3; ++a) voxels *= io->GetDimensions(a);
    if (voxels == 0) fail("the volume has no voxel");
    if (voxels > kMaxVoxels)
      fail("the volume has " + std::to_string(voxels) + " voxels, more than 2^30");

    if (const std::optional<std::uint64_t> offset = rawDataOffset(path)) {
      const std::uint64_t need = *offset + static_cast<std::uint64_t>(io->GetImageSizeInBytes());
      const std::uint64_t have = fileSize(path);
      if (have < need)
        fail("truncated: its header says the voxels end at byte " + std::to_string(need) +
             ", the file has " + std::to_string(have) + " bytes");
    }

    using C = itk::IOComponentEnum;
    const C type = io->GetComponentType();
    const bool small_integer = type == C::UCHAR || type == C::CHAR || type == C::USHORT ||
                               type == C::SHORT || type == C::INT;
    const bool other_number = type == C::UINT || type == C::ULONG || type == C::LONG ||
                              type == C::LONGLONG || type == C::ULONGLONG || type == C::FLOAT ||
                              type == C::DOUBLE;
    if (!small_integer && !other_number)
      fail("labels of type " + itk::ImageIOBase::GetComponentTypeAsString(type) +
           " are not supported (integers or floating point numbers are)");

    LabelVolumeHeader h{};
    std::string out(sizeof h + voxels * sizeof(std::int32_t), '\0');
    auto* labels = reinterpret_cast<std::int32_t*>(&out[sizeof h]);
    itk::ImageBase<3>::ConstPointer geometry;
    if (small_integer) {
      auto image = readImage<std::int32_t>(io, path);
      std::memcpy(labels, image->GetBufferPointer(), voxels * sizeof(std::int32_t));
      geometry = image.GetPointer();
    } else {
      // Every integer of 32 bits is exact in a double; anything else (a
      // fraction, a NaN, a count beyond 2^31) is not a label.
      auto image = readImage<double>(io, path);
      const double* value = image->GetBufferPointer();
      for (std::uint64_t i = 0; i < voxels; ++i) {
        const double x = value[i];
        if (!(x >= -2147483648.0 && x < 2147483648.0 && x == std::floor(x))) {
          std::ostringstream what;
          what.precision(17);
          what << "voxel " << i << " has the label " << x
               << ", not an integer in [-2^31, 2^31): not a label volume";
          fail(what.str());
        }
        labels[i] = static_cast<std::int32_t>(x);
      }
      geometry = image.GetPointer();
    }
    const auto region = geometry->GetLargestPossibleRegion();
    for (unsigned a = 0; a < 3; ++a) {
      if (region.GetIndex()[a] != 0) fail("the volume's index does not start at 0");
      h.size[a] = static_cast<std::int32_t>(region.GetSize()[a]);
      h.spacing[a] = geometry->GetSpacing()[a];
      h.origin[a] = geometry->GetOrigin()[a];
      for (unsigned b = 0; b < 3; ++b) h.direction[3 * a + b] = geometry->GetDirection()(a, b);
    }
    std::memcpy(&out[0], &h, sizeof h);
    return out;
  } catch (const itk::ExceptionObject& e) {
    fail(std::string("cannot be read (corrupt or truncated?): ") +
         oneLine(e.GetDescription() ? e.GetDescription() : "ITK error"));
  }
  return {};
}

}  // namespace cannula::geometry::detail
