#include "cannula/core/disk_cache.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <vector>

#include "cannula/core/error.h"
#include "cannula/core/files.h"

namespace cannula {

namespace {

namespace fs = std::filesystem;

bool isHex(char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); }
bool isKindChar(char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z'); }

bool validKey(const std::string& key) {
  return key.size() >= 16 && key.size() <= 64 && std::all_of(key.begin(), key.end(), isHex);
}
bool validKind(const std::string& kind) {
  return !kind.empty() && kind.size() <= 16 && std::all_of(kind.begin(), kind.end(), isKindChar);
}

// "<key>.<kind>": an entry of any kind.
bool isEntryName(const std::string& name) {
  const std::size_t dot = name.find('.');
  return dot != std::string::npos && validKey(name.substr(0, dot)) &&
         validKind(name.substr(dot + 1));
}

// "<key>.<kind>.tmp-<pid>": what writeFileAtomically leaves when a process
// dies mid-write.
bool isLeftoverName(const std::string& name) {
  const std::size_t tmp = name.rfind(".tmp-");
  if (tmp == std::string::npos || !isEntryName(name.substr(0, tmp))) return false;
  const std::string pid = name.substr(tmp + 5);
  return !pid.empty() &&
         std::all_of(pid.begin(), pid.end(), [](char c) { return c >= '0' && c <= '9'; });
}

std::uint64_t mix(std::uint64_t x) {  // splitmix64's finaliser
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ull;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebull;
  x ^= x >> 31;
  return x;
}

// One write at a time in this process: writeFileAtomically's temporary file
// is named by the process, so two threads writing the same entry would share
// it.
std::mutex& writeMutex() {
  static std::mutex m;
  return m;
}

}  // namespace

std::string defaultCacheFolder(const std::string& xdg_cache_home, const std::string& home) {
  if (!xdg_cache_home.empty() && fs::path(xdg_cache_home).is_absolute())
    return (fs::path(xdg_cache_home) / "cannula").string();
  if (!home.empty()) return (fs::path(home) / ".cache" / "cannula").string();
  return "";
}

std::optional<std::uint64_t> parseByteSize(const std::string& text) {
  std::size_t used = 0;
  double value = 0.0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  std::string unit = text.substr(used);
  double scale = 1.0;
  if (!unit.empty()) {
    const char c = static_cast<char>(std::toupper(static_cast<unsigned char>(unit[0])));
    const std::string rest = unit.substr(1);
    const double k = 1024.0;
    if (c == 'K' || c == 'M' || c == 'G' || c == 'T') {
      scale = c == 'K' ? k : c == 'M' ? k * k : c == 'G' ? k * k * k : k * k * k * k;
      if (!rest.empty() && rest != "B" && rest != "iB") return std::nullopt;
    } else if (unit != "B") {
      return std::nullopt;
    }
  }
  const double bytes = value * scale;
  if (!std::isfinite(bytes) || !(bytes >= 1.0) || bytes > 1.8e19) return std::nullopt;
  return static_cast<std::uint64_t>(bytes);
}

std::uint64_t hashBytes(const void* data, std::size_t size, std::uint64_t seed) {
  // Four independent lanes over 32-byte blocks (each lane's multiply chain
  // waits only on itself, so the loop runs about four times faster than one
  // chain), then the remaining words on lane 0 and the last bytes.
  constexpr std::uint64_t kMul = 0x9e3779b97f4a7c15ull, kMul2 = 0xff51afd7ed558ccdull;
  const auto* p = static_cast<const unsigned char*>(data);
  const std::uint64_t start = mix(seed ^ kMul) ^ size;
  std::uint64_t lane[4] = {start, start ^ 0x243f6a8885a308d3ull, start ^ 0x13198a2e03707344ull,
                           start ^ 0xa4093822299f31d0ull};
  const auto step = [](std::uint64_t h, std::uint64_t w) {
    h = (h ^ (w * kMul)) * kMul2;
    return h ^ (h >> 32);
  };
  std::size_t i = 0;
  for (; i + 32 <= size; i += 32) {
    std::uint64_t w[4];
    std::memcpy(w, p + i, 32);
    for (int k = 0; k < 4; ++k) lane[k] = step(lane[k], w[k]);
  }
  for (; i + 8 <= size; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, p + i, 8);
    lane[0] = step(lane[0], w);
  }
  std::uint64_t tail = 0;
  for (std::size_t k = 0; i + k < size; ++k) tail |= std::uint64_t{p[i + k]} << (8 * k);
  std::uint64_t h = mix(lane[0] ^ tail);
  for (int k = 1; k < 4; ++k) h = mix(h ^ lane[k]);
  return h;
}

std::string hexKey(std::uint64_t v) {
  static const char* digits = "0123456789abcdef";
  std::string s(16, '0');
  for (int i = 15; i >= 0; --i, v >>= 4) s[static_cast<std::size_t>(i)] = digits[v & 0xfu];
  return s;
}

DiskCache::DiskCache(std::string folder, std::uint64_t max_bytes)
    : folder_(std::move(folder)), max_bytes_(max_bytes) {}

std::string DiskCache::path(const std::string& key, const std::string& kind) const {
  if (!validKey(key)) throw std::invalid_argument("DiskCache: malformed key \"" + key + "\"");
  if (!validKind(kind)) throw std::invalid_argument("DiskCache: malformed kind \"" + kind + "\"");
  return (fs::path(folder_) / (key + "." + kind)).string();
}

std::optional<std::string> DiskCache::read(const std::string& key, const std::string& kind) const {
  if (!enabled()) return std::nullopt;
  const std::string file = path(key, kind);
  // Only a regular file (a FIFO in the folder would block the read), read
  // in one go at its size: entries are hundreds of MB.
  const int fd = ::open(file.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return std::nullopt;
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return std::nullopt;
  }
  std::optional<std::string> bytes;
  try {
    bytes.emplace(static_cast<std::size_t>(st.st_size), '\0');
  } catch (const std::exception&) {
    ::close(fd);
    return std::nullopt;
  }
  std::size_t done = 0;
  while (done < bytes->size()) {
    const ssize_t n = ::read(fd, &(*bytes)[done], bytes->size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  if (done != bytes->size()) return std::nullopt;  // changed while read: a miss
  // Recently used; a read-only folder just keeps its order.
  ::utimensat(AT_FDCWD, file.c_str(), nullptr, 0);
  return bytes;
}

MappedEntry::~MappedEntry() {
  if (data_ != nullptr) ::munmap(const_cast<char*>(data_), size_);
}

std::optional<MappedEntry> DiskCache::map(const std::string& key, const std::string& kind) const {
  if (!enabled()) return std::nullopt;
  const std::string file = path(key, kind);
  const int fd = ::open(file.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return std::nullopt;
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode) || st.st_size <= 0) {
    ::close(fd);
    return std::nullopt;
  }
  const auto size = static_cast<std::size_t>(st.st_size);
  void* p = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
  ::close(fd);
  if (p == MAP_FAILED) return std::nullopt;
  ::utimensat(AT_FDCWD, file.c_str(), nullptr, 0);
  return MappedEntry(static_cast<const char*>(p), size);
}

std::string DiskCache::write(const std::string& key, const std::string& kind,
                             const std::string& bytes) const {
  if (!enabled()) return "";
  const std::string file = path(key, kind);
  std::lock_guard<std::mutex> lock(writeMutex());
  std::error_code ec;
  fs::create_directories(folder_, ec);
  if (ec) throwInputError(folder_, "", "cannot create the cache folder: " + ec.message());
  writeFileAtomically(file, bytes);
  evict(fs::path(file).filename().string());
  return file;
}

void DiskCache::remove(const std::string& key, const std::string& kind) const {
  if (!enabled()) return;
  std::error_code ec;
  fs::remove(path(key, kind), ec);
}

namespace {

struct Entry {
  fs::file_time_type used;
  std::uint64_t bytes;
  std::string name;
};

// The folder's entries; leftovers of dead writes older than an hour are
// removed on the way (a live write's temporary file is younger).
std::vector<Entry> listEntries(const std::string& folder, bool clean_leftovers) {
  std::vector<Entry> entries;
  std::error_code ec;
  fs::directory_iterator it(folder, ec), end;
  const auto now = fs::file_time_type::clock::now();
  for (; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    std::error_code e;
    if (!it->is_regular_file(e) || e) continue;
    const auto time = fs::last_write_time(it->path(), e);
    if (e) continue;  // removed meanwhile
    if (isEntryName(name)) {
      const std::uintmax_t size = fs::file_size(it->path(), e);
      if (!e) entries.push_back({time, static_cast<std::uint64_t>(size), name});
    } else if (clean_leftovers && isLeftoverName(name) && now - time > std::chrono::hours(1)) {
      fs::remove(it->path(), e);
    }
  }
  return entries;
}

}  // namespace

std::uint64_t DiskCache::sizeBytes() const {
  if (!enabled()) return 0;
  std::uint64_t total = 0;
  for (const Entry& e : listEntries(folder_, false)) total += e.bytes;
  return total;
}

void DiskCache::evict(const std::string& keep) const {
  if (!enabled() || max_bytes_ == 0) return;
  std::vector<Entry> entries = listEntries(folder_, true);
  std::uint64_t total = 0;
  for (const Entry& e : entries) total += e.bytes;
  if (total <= max_bytes_) return;
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return a.used != b.used ? a.used < b.used : a.name < b.name;
  });
  for (const Entry& e : entries) {
    if (total <= max_bytes_) break;
    if (e.name == keep) continue;
    std::error_code ec;
    fs::remove(fs::path(folder_) / e.name, ec);  // gone already: another process evicted it
    total -= e.bytes;
  }
}

}  // namespace cannula
