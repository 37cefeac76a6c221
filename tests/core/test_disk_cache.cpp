// The content-addressed disk cache (core/disk_cache.h): entries by key and
// kind, touch on read, least-recently-used eviction under a size bound that
// keeps the entry just written, the default folder, sizes and hashes.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <vector>

#include "cannula/core/disk_cache.h"
#include "cannula/core/error.h"
#include "test_util.h"

namespace cannula {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

std::string key(int i) { return hexKey(static_cast<std::uint64_t>(i) * 0x1234567u + 1u); }

// Sets an entry's last use `age_s` seconds back.
void age(const DiskCache& cache, const std::string& k, const std::string& kind, int age_s) {
  fs::last_write_time(cache.path(k, kind),
                      fs::file_time_type::clock::now() - std::chrono::seconds(age_s));
}

TEST(DiskCache, WritesAndReadsEntriesByKeyAndKind) {
  TempDir dir;
  const DiskCache cache(dir.file("c/sub"));
  EXPECT_FALSE(cache.read(key(1), "sdf"));
  const std::string bytes("\0binary\xff", 8);
  const std::string file = cache.write(key(1), "sdf", bytes);
  EXPECT_EQ(file, dir.file("c/sub/" + key(1) + ".sdf"));
  ASSERT_TRUE(cache.read(key(1), "sdf"));
  EXPECT_EQ(*cache.read(key(1), "sdf"), bytes);
  EXPECT_FALSE(cache.read(key(1), "mesh"));  // the kind is part of the name
  cache.write(key(1), "sdf", "other");       // replaced atomically
  EXPECT_EQ(*cache.read(key(1), "sdf"), "other");
  EXPECT_EQ(cache.sizeBytes(), 5u);
  cache.remove(key(1), "sdf");
  EXPECT_FALSE(cache.read(key(1), "sdf"));
  cache.remove(key(1), "sdf");  // absent: no error
}

TEST(DiskCache, DisabledWhenTheFolderIsEmpty) {
  const DiskCache off("");
  EXPECT_FALSE(off.enabled());
  EXPECT_EQ(off.write(key(1), "sdf", "x"), "");
  EXPECT_FALSE(off.read(key(1), "sdf"));
  EXPECT_EQ(off.sizeBytes(), 0u);
}

TEST(DiskCache, RefusesMalformedKeysAndKinds) {
  TempDir dir;
  const DiskCache cache(dir.path().string());
  EXPECT_THROW(cache.path("../../etc/passwd", "sdf"), std::invalid_argument);
  EXPECT_THROW(cache.path("abc", "sdf"), std::invalid_argument);  // too short
  EXPECT_THROW(cache.path(key(1), "s/df"), std::invalid_argument);
  EXPECT_THROW(cache.path(key(1), ""), std::invalid_argument);
  EXPECT_THROW(cache.path("ABCDEF0123456789", "sdf"), std::invalid_argument);
}

TEST(DiskCache, EvictsTheLeastRecentlyUsedAndKeepsTheEntryJustWritten) {
  TempDir dir;
  const DiskCache cache(dir.path().string(), 300);
  const std::string hundred(100, 'x');
  cache.write(key(1), "sdf", hundred);
  cache.write(key(2), "mesh", hundred);
  cache.write(key(3), "sdf", hundred);
  age(cache, key(1), "sdf", 300);
  age(cache, key(2), "mesh", 200);
  age(cache, key(3), "sdf", 100);
  ASSERT_TRUE(cache.read(key(1), "sdf"));  // touched: now the most recent
  cache.write(key(4), "sdf", hundred);     // 400 > 300: the oldest use goes, key 2
  EXPECT_FALSE(fs::exists(cache.path(key(2), "mesh")));
  EXPECT_TRUE(fs::exists(cache.path(key(1), "sdf")));
  EXPECT_TRUE(fs::exists(cache.path(key(3), "sdf")));
  EXPECT_TRUE(fs::exists(cache.path(key(4), "sdf")));
  EXPECT_EQ(cache.sizeBytes(), 300u);

  // An entry larger than the bound evicts everything else but stays.
  cache.write(key(5), "sdf", std::string(1000, 'y'));
  EXPECT_TRUE(cache.read(key(5), "sdf"));
  EXPECT_EQ(cache.sizeBytes(), 1000u);
}

TEST(DiskCache, EvictionLeavesOtherFilesAlone) {
  TempDir dir;
  const DiskCache cache(dir.path().string(), 10);
  const std::string notes = dir.write("notes.txt", std::string(100, 'n'));
  const std::string upper = dir.write("ABCDEF0123456789ABCDEF.sdf", std::string(100, 'n'));
  const std::string young = dir.write(key(9) + ".sdf.tmp-12345", std::string(100, 't'));
  const std::string old = dir.write(key(8) + ".sdf.tmp-777", std::string(100, 't'));
  fs::last_write_time(old, fs::file_time_type::clock::now() - std::chrono::hours(2));
  cache.write(key(1), "sdf", std::string(20, 'x'));
  EXPECT_TRUE(fs::exists(notes));
  EXPECT_TRUE(fs::exists(upper));
  EXPECT_TRUE(fs::exists(young));  // a live write's temporary file
  EXPECT_FALSE(fs::exists(old));   // a dead one's
  EXPECT_TRUE(fs::exists(cache.path(key(1), "sdf")));
}

TEST(DiskCache, AFifoOrFolderIsAMissNeverAWait) {
  TempDir dir;
  const DiskCache cache(dir.path().string());
  ASSERT_EQ(::mkfifo(cache.path(key(1), "sdf").c_str(), 0600), 0);
  fs::create_directories(cache.path(key(2), "sdf"));
  EXPECT_FALSE(cache.read(key(1), "sdf"));
  EXPECT_FALSE(cache.read(key(2), "sdf"));
}

TEST(DiskCache, AFolderThatCannotBeCreatedIsAnInputErrorNamingIt) {
  TempDir dir;
  const std::string file = dir.write("plain", "x");
  const DiskCache cache(file + "/cache");
  try {
    cache.write(key(1), "sdf", "x");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
  }
  EXPECT_FALSE(cache.read(key(1), "sdf"));
}

// Several processes writing and reading the same entries under a bound (the
// folder is all they share): every read is a whole entry, no temporary file
// is left and the bound holds at the end.
TEST(DiskCache, ConcurrentProcessesSeeWholeEntries) {
  TempDir dir;
  const std::uint64_t bound = 4000;
  std::vector<pid_t> children;
  for (int t = 0; t < 4; ++t) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      int torn = 0;
      const DiskCache cache(dir.path().string(), bound);
      for (int i = 0; i < 200; ++i) {
        const std::string k = key(i % 10);
        const std::string value(500 + 10 * (i % 10), static_cast<char>('a' + (i % 10)));
        if ((i + t) % 2 == 0) {
          cache.write(k, "sdf", value);
        } else if (const auto got = cache.read(k, "sdf")) {
          if (*got != value) ++torn;
        }
      }
      ::_exit(torn == 0 ? 0 : 1);
    }
    children.push_back(pid);
  }
  for (const pid_t pid : children) {
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "a reader saw a torn entry";
  }
  const DiskCache cache(dir.path().string(), bound);
  EXPECT_LE(cache.sizeBytes(), bound);
  EXPECT_GT(cache.sizeBytes(), 0u);
  for (const auto& e : fs::directory_iterator(dir.path()))
    EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos) << e.path();
}

TEST(DefaultCacheFolder, XdgCacheHomeElseHomeDotCache) {
  EXPECT_EQ(defaultCacheFolder("/x/cache", "/home/u"), "/x/cache/cannula");
  EXPECT_EQ(defaultCacheFolder("", "/home/u"), "/home/u/.cache/cannula");
  EXPECT_EQ(defaultCacheFolder("relative/cache", "/home/u"), "/home/u/.cache/cannula");
  EXPECT_EQ(defaultCacheFolder("", ""), "");
}

TEST(ParseByteSize, BytesAndBinaryMultiples) {
  EXPECT_EQ(parseByteSize("1234"), 1234u);
  EXPECT_EQ(parseByteSize("2G"), std::uint64_t{2} << 30);
  EXPECT_EQ(parseByteSize("2GiB"), std::uint64_t{2} << 30);
  EXPECT_EQ(parseByteSize("512M"), std::uint64_t{512} << 20);
  EXPECT_EQ(parseByteSize("1.5k"), 1536u);
  EXPECT_EQ(parseByteSize("100B"), 100u);
  for (const char* bad : {"", "0", "-5", "2X", "nan", "inf", "1e40", "G", "2Gb!"})
    EXPECT_FALSE(parseByteSize(bad)) << bad;
}

TEST(HashBytes, DependsOnEveryByteSeedAndLength) {
  const std::string a(100, 'a');
  std::string b = a;
  b[57] = 'b';
  EXPECT_EQ(hashBytes(a.data(), a.size()), hashBytes(a.data(), a.size()));
  EXPECT_NE(hashBytes(a.data(), a.size()), hashBytes(b.data(), b.size()));
  EXPECT_NE(hashBytes(a.data(), a.size()), hashBytes(a.data(), a.size(), 1));
  EXPECT_NE(hashBytes(a.data(), 99), hashBytes(a.data(), 100));
  // Every position (each of the four 8-byte lanes of a 32-byte block, the
  // words past the last block, the last bytes), and two swapped words.
  for (std::size_t i = 0; i < a.size(); ++i) {
    std::string c = a;
    c[i] = 'c';
    EXPECT_NE(hashBytes(c.data(), c.size()), hashBytes(a.data(), a.size())) << i;
  }
  std::string d = a, e = a;
  d[0] = 'x';
  d[8] = 'y';
  e[0] = 'y';
  e[8] = 'x';
  EXPECT_NE(hashBytes(d.data(), d.size()), hashBytes(e.data(), e.size()));
  const std::string zeros(9, '\0');
  EXPECT_NE(hashBytes(zeros.data(), 8), hashBytes(zeros.data(), 9));
  EXPECT_EQ(hexKey(0x1f), "000000000000001f");
}

}  // namespace
}  // namespace cannula
