/// @file
/// A content-addressed cache of opaque bytes on disk, shared by every layer
/// (distance fields, preprocessed meshes, ...) and by every process that
/// names the same folder.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

namespace cannula {

/// Default size bound of a DiskCache: 2 GiB.
constexpr std::uint64_t kDefaultCacheMaxBytes = std::uint64_t{2} << 30;

/// The user's cache folder: XDG_CACHE_HOME/cannula when `xdg_cache_home` is
/// an absolute path (the XDG spec ignores a relative one), else
/// HOME/.cache/cannula when `home` is not empty, else "" (no cache). The
/// caller reads the environment (the command line does; the library never).
std::string defaultCacheFolder(const std::string& xdg_cache_home, const std::string& home);

/// Reads a size such as "2147483648", "512M", "2G" or "1.5GiB" (K, M, G, T
/// are binary multiples; an optional "iB" or "B" after them); nullopt when
/// it is not a positive finite size.
std::optional<std::uint64_t> parseByteSize(const std::string& text);

/// 64-bit hash of bytes (fast, not cryptographic), for content keys:
/// hashBytes(b, seed) is the same on every run and machine of the same
/// byte order. Chain calls through `seed` to hash several pieces.
std::uint64_t hashBytes(const void* data, std::size_t size, std::uint64_t seed = 0);
/// `v` as 16 lowercase hex digits (a cache key).
std::string hexKey(std::uint64_t v);

/// A cache entry's bytes mapped read-only into memory (no copy, so a large
/// entry costs only the pages read); unmapped when destroyed. The cache
/// replaces entries by rename and removes them by unlink, so a mapping stays
/// valid while held.
class MappedEntry {
 public:
  MappedEntry(const char* data, std::size_t size) : data_(data), size_(size) {}
  MappedEntry(MappedEntry&& other) noexcept : data_(other.data_), size_(other.size_) {
    other.data_ = nullptr;
    other.size_ = 0;
  }
  MappedEntry(const MappedEntry&) = delete;
  MappedEntry& operator=(const MappedEntry&) = delete;
  MappedEntry& operator=(MappedEntry&&) = delete;
  ~MappedEntry();
  const char* data() const { return data_; }
  std::size_t size() const { return size_; }

 private:
  const char* data_;
  std::size_t size_;
};

/// A folder of entries FOLDER/<key>.<kind>: `key` is 16 to 64 lowercase hex
/// digits (a content hash, see hashBytes/hexKey), `kind` 1 to 16 lowercase
/// letters or digits saying what the entry holds ("sdf", "mesh", ...). The
/// cache never interprets the bytes: a reader checks what it reads (format
/// version, checksum) and treats anything wrong as a miss.
///
/// Least recently used eviction: every read touches the entry (its
/// modification time is set to now), every write is followed by removing
/// the entries read or written longest ago until the folder's entries
/// (files named like entries, of any kind, plus write leftovers older than
/// an hour) take at most max_bytes. The entry just written is never
/// removed, even when it alone exceeds the bound. Files not named like
/// entries are never touched.
///
/// Safe when several processes (or threads) share the folder: writes are
/// atomic (a temporary file and a rename), a reader sees a whole entry or
/// none, and an entry another process removes meanwhile is a miss. Two
/// processes evicting at once may together remove a little more than
/// needed, never a file that is not an entry.
class DiskCache {
 public:
  /// `folder` empty: a disabled cache (every read misses, writes do
  /// nothing). The folder is created on the first write. max_bytes 0: no
  /// bound.
  explicit DiskCache(std::string folder = "", std::uint64_t max_bytes = kDefaultCacheMaxBytes);

  bool enabled() const { return !folder_.empty(); }
  const std::string& folder() const { return folder_; }
  std::uint64_t maxBytes() const { return max_bytes_; }

  /// FOLDER/<key>.<kind>. Throws std::invalid_argument for a malformed key
  /// or kind (a programming error, never user input).
  std::string path(const std::string& key, const std::string& kind) const;

  /// The entry's bytes, and touches it; nullopt when the cache is disabled
  /// or the entry is missing, not a regular file or unreadable. Never throws
  /// for the cache's state.
  std::optional<std::string> read(const std::string& key, const std::string& kind) const;

  /// As read(), without copying: the entry mapped into memory (an empty
  /// entry is a miss).
  std::optional<MappedEntry> map(const std::string& key, const std::string& kind) const;

  /// Writes the entry atomically (creating the folder), then evicts as the
  /// class comment says. Returns the entry's path ("" when disabled).
  /// Throws cannula::InputError naming the folder or file when the folder
  /// cannot be created or the entry written.
  std::string write(const std::string& key, const std::string& kind,
                    const std::string& bytes) const;

  /// Removes the entry (a reader that found it corrupt); no error if absent.
  void remove(const std::string& key, const std::string& kind) const;

  /// Total bytes of the folder's entries (0 when disabled or absent).
  std::uint64_t sizeBytes() const;

  /// Evicts least recently used entries until the entries take at most
  /// max_bytes, keeping `keep` (a file name in the folder, may be empty).
  void evict(const std::string& keep = "") const;

 private:
  std::string folder_;
  std::uint64_t max_bytes_;
};

}  // namespace cannula
