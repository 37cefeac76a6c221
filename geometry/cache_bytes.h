// Private to the geometry layer: plain binary records for the disk cache
// (this machine's byte order; an entry is only ever read where it was
// written, and its reader checks a format tag and checksum first).
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace cannula::geometry::detail {

// A writer made with counting = true only counts: it tells how many bytes
// the same calls would write, so a large record can be sized once instead
// of grown by copies (run the writes through a counting writer, then
// reserve() a real one).
class ByteWriter {
 public:
  explicit ByteWriter(bool counting = false) : counting_(counting) {}
  template <class T>
  void pod(const T& v) {
    put(reinterpret_cast<const char*>(&v), sizeof v);
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    pod(static_cast<std::uint64_t>(v.size()));
    // An empty vector's data() may be null, which append and memcpy must not get.
    if (!v.empty()) put(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  /// Bytes written (or counted) so far.
  std::size_t size() const { return counting_ ? counted_ : out_.size(); }
  void reserve(std::size_t bytes) { out_.reserve(bytes); }
  std::string& bytes() { return out_; }

 private:
  void put(const char* data, std::size_t size) {
    if (counting_)
      counted_ += size;
    else
      out_.append(data, size);
  }
  bool counting_;
  std::size_t counted_ = 0;
  std::string out_;
};

// Every read checks the bytes left: a short or malformed record makes ok()
// false, never reads past the end.
class ByteReader {
 public:
  // Asks the kernel to back a large, not yet touched buffer with huge pages
  // (transparent huge pages in "madvise" mode, Debian's default): a 200 MB
  // mesh entry is then read with a few hundred page faults instead of
  // fifty thousand. A hint only; nothing changes where it is not honoured.
  static void adviseHugePages(const void* data, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20;
    if (data == nullptr || bytes < 2 * kHuge) return;
    const auto begin = reinterpret_cast<std::uintptr_t>(data);
    const std::uintptr_t first = (begin + kHuge - 1) & ~(kHuge - 1);
    const std::uintptr_t last = (begin + bytes) & ~(kHuge - 1);
    if (last > first) ::madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#else
    (void)data;
    (void)bytes;
#endif
  }

  ByteReader(const char* data, std::size_t size) : p_(data), end_(data + size) {}
  template <class T>
  bool pod(T& v) {
    if (!ok_ || static_cast<std::size_t>(end_ - p_) < sizeof v) return ok_ = false;
    std::memcpy(static_cast<void*>(&v), p_, sizeof v);
    p_ += sizeof v;
    return true;
  }
  template <class T>
  bool vec(std::vector<T>& v) {
    std::uint64_t n = 0;
    if (!pod(n) || n > static_cast<std::uint64_t>(end_ - p_) / sizeof(T)) return ok_ = false;
    v.clear();
    v.reserve(static_cast<std::size_t>(n));
    adviseHugePages(v.data(), v.capacity() * sizeof(T));
    v.resize(static_cast<std::size_t>(n));
    if (!v.empty()) std::memcpy(static_cast<void*>(v.data()), p_, v.size() * sizeof(T));
    p_ += v.size() * sizeof(T);
    return true;
  }
  bool ok() const { return ok_; }
  bool atEnd() const { return ok_ && p_ == end_; }

 private:
  const char* p_;
  const char* end_;
  bool ok_ = true;
};

}  // namespace cannula::geometry::detail
