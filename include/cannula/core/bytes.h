/// @file
/// Little-endian binary fields for the binary file writers (STL, PLY).
#pragma once

#include <cstdint>
#include <cstring>
#include <string>

namespace cannula {

/// Appends `v` as 4 little-endian bytes.
inline void appendU32LE(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out += static_cast<char>((v >> (8 * i)) & 0xffu);
}

/// Appends `v` rounded to a float, as its 4 little-endian IEEE 754 bytes.
inline void appendF32LE(std::string& out, double v) {
  const float f = static_cast<float>(v);
  std::uint32_t bits;
  std::memcpy(&bits, &f, 4);
  appendU32LE(out, bits);
}

}  // namespace cannula
