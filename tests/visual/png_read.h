// A PNG reader for tests: 8-bit RGB or RGBA, not interlaced (what Chromium's
// --screenshot writes), decoded with zlib. Returns false on anything else.
#pragma once

#include <zlib.h>

#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

namespace cannula::test {

struct Rgba {
  int width = 0, height = 0;
  std::vector<std::uint8_t> pixels;  ///< width * height * 4, rows top to bottom
};

inline bool readPng(const std::string& bytes, Rgba& out) {
  const auto u32 = [&](std::size_t at) {
    return (std::uint32_t(std::uint8_t(bytes[at])) << 24) |
           (std::uint32_t(std::uint8_t(bytes[at + 1])) << 16) |
           (std::uint32_t(std::uint8_t(bytes[at + 2])) << 8) | std::uint8_t(bytes[at + 3]);
  };
  if (bytes.size() < 8 || bytes.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0) return false;
  std::string idat;
  int channels = 0;
  for (std::size_t at = 8; at + 12 <= bytes.size();) {
    const std::uint32_t length = u32(at);
    const std::string type = bytes.substr(at + 4, 4);
    if (at + 12 + length > bytes.size()) return false;
    const std::size_t data = at + 8;
    if (type == "IHDR") {
      out.width = static_cast<int>(u32(data));
      out.height = static_cast<int>(u32(data + 4));
      const int depth = std::uint8_t(bytes[data + 8]), colour = std::uint8_t(bytes[data + 9]);
      const int interlace = std::uint8_t(bytes[data + 12]);
      if (depth != 8 || interlace != 0 || (colour != 2 && colour != 6)) return false;
      channels = colour == 6 ? 4 : 3;
    } else if (type == "IDAT") {
      idat += bytes.substr(data, length);
    } else if (type == "IEND") {
      break;
    }
    at += 12 + length;
  }
  if (channels == 0 || out.width <= 0 || out.height <= 0) return false;
  const std::size_t stride = static_cast<std::size_t>(out.width) * channels;
  std::vector<std::uint8_t> raw((stride + 1) * static_cast<std::size_t>(out.height));
  uLongf size = raw.size();
  if (uncompress(raw.data(), &size, reinterpret_cast<const Bytef*>(idat.data()), idat.size()) !=
          Z_OK ||
      size != raw.size())
    return false;
  std::vector<std::uint8_t> prev(stride, 0), row(stride);
  out.pixels.assign(static_cast<std::size_t>(out.width) * out.height * 4, 255);
  for (int y = 0; y < out.height; ++y) {
    const std::uint8_t* line = raw.data() + static_cast<std::size_t>(y) * (stride + 1);
    const int filter = line[0];
    for (std::size_t i = 0; i < stride; ++i) {
      const int a = i >= std::size_t(channels) ? row[i - channels] : 0, b = prev[i],
                c = i >= std::size_t(channels) ? prev[i - channels] : 0;
      int predicted = 0;
      switch (filter) {
        case 0:
          predicted = 0;
          break;
        case 1:
          predicted = a;
          break;
        case 2:
          predicted = b;
          break;
        case 3:
          predicted = (a + b) / 2;
          break;
        case 4: {
          const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
          predicted = (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
          break;
        }
        default:
          return false;
      }
      row[i] = static_cast<std::uint8_t>(line[1 + i] + predicted);
    }
    for (int x = 0; x < out.width; ++x)
      for (int k = 0; k < channels; ++k)
        out.pixels[(static_cast<std::size_t>(y) * out.width + x) * 4 + k] =
            row[static_cast<std::size_t>(x) * channels + k];
    prev = row;
  }
  return true;
}

}  // namespace cannula::test
