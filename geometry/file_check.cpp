#include "file_check.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstring>

#include "cannula/core/error.h"

namespace cannula::geometry::detail {

namespace {

// What a stat() mode is, for "is a ..., not a regular file".
std::string kindOf(mode_t mode) {
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

std::string notRegular(mode_t mode) {
  if (S_ISDIR(mode)) return "is a folder, not a file";
  return "is " + kindOf(mode) + ", not a regular file";
}

// Opens without blocking (O_NONBLOCK makes open() of a FIFO return at once)
// and checks the descriptor itself; -1 with `why` set when it is refused.
int openRegular(const std::string& path, std::string& why, std::uint64_t& size) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    why = std::string("cannot be read: ") + std::strerror(errno);
    return -1;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    why = std::string("cannot be read: ") + std::strerror(errno);
  } else if (!S_ISREG(st.st_mode)) {
    why = notRegular(st.st_mode);
  }
  if (!why.empty()) {
    ::close(fd);
    return -1;
  }
  size = static_cast<std::uint64_t>(st.st_size);
  return fd;
}

}  // namespace

std::string unreadableReason(const std::string& path, std::uint64_t& size) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT || errno == ENOTDIR) return "no such file";
    return std::string("cannot be read: ") + std::strerror(errno);
  }
  if (!S_ISREG(st.st_mode)) return notRegular(st.st_mode);
  std::string why;
  const int fd = openRegular(path, why, size);
  if (fd >= 0) ::close(fd);
  return why;
}

std::uint64_t checkReadable(const std::string& path) {
  std::uint64_t size = 0;
  const std::string why = unreadableReason(path, size);
  if (!why.empty()) throwInputError(path, "", why);
  return size;
}

const FileSource& fileOf(const ObstacleSpec& spec) {
  if (const FileSource* file = spec.file()) return *file;
  throwInputError(spec.scene_file, spec.key,
                  std::string("a ") + kindName(spec.kind) + " obstacle needs a file");
}

std::uint64_t checkSpecFile(const ObstacleSpec& spec) {
  if (spec.scene_file.empty()) return checkReadable(spec.path());
  std::uint64_t size = 0;
  const std::string why = unreadableReason(spec.path(), size);
  if (!why.empty()) throwInputError(spec.scene_file, spec.key + ".file", spec.path() + ": " + why);
  return size;
}

std::string readRegularFile(const std::string& path) {
  std::uint64_t size = checkReadable(path);
  std::string why;
  const int fd = openRegular(path, why, size);
  if (fd < 0) throwInputError(path, "", why);
  std::string content;
  try {
    content.resize(static_cast<std::size_t>(size));
  } catch (const std::exception&) {
    ::close(fd);
    throwInputError(path, "", "not enough memory to read its " + std::to_string(size) + " bytes");
  }
  std::size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::read(fd, &content[done], content.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(fd);
      throwInputError(path, "", std::string("read error: ") + std::strerror(err));
    }
    if (n == 0) break;  // shrank while being read
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  content.resize(done);
  return content;
}

void checkCountFits(const std::string& file, const std::string& where, std::uint64_t count,
                    std::uint64_t min_bytes_each, std::uint64_t available, const std::string& items,
                    std::uint64_t slack) {
  std::uint64_t needed = 0;
  if (!__builtin_mul_overflow(count, min_bytes_each, &needed) &&
      (needed <= available || needed - available <= slack))
    return;
  throwInputError(file, where,
                  "the header says " + std::to_string(count) + " " + items + " (at least " +
                      std::to_string(min_bytes_each) + " bytes each) but the file has only " +
                      std::to_string(available) + " bytes for them");
}

std::string lowerExtension(const std::string& path) {
  const auto dot = path.find_last_of('.');
  const auto slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string ext = path.substr(dot + 1);
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

}  // namespace cannula::geometry::detail
