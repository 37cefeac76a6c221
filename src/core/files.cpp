#include "cannula/core/files.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "cannula/core/error.h"

namespace cannula {

std::string readFile(const std::string& path) {
  // Only regular files: opening a FIFO blocks, and /dev/zero never ends.
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
    throwInputError(path, "",
                    S_ISDIR(st.st_mode) ? "cannot read file: it is a folder"
                    : S_ISFIFO(st.st_mode)
                        ? "cannot read file: it is a FIFO (named pipe), not a regular file"
                        : "cannot read file: it is a device or socket, not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throwInputError(path, "", std::string("cannot read file: ") + std::strerror(errno));
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) throwInputError(path, "", "error while reading the file");
  return s.str();
}

void writeFileAtomically(const std::string& path, const std::string& content) {
  const std::string temp = path + ".tmp-" + std::to_string(::getpid());
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) throwInputError(path, "", std::string("cannot write file: ") + std::strerror(errno));
    out << content;
    out.flush();
    if (!out) {
      std::remove(temp.c_str());
      throwInputError(path, "", "error while writing the file");
    }
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::remove(temp.c_str());
    throwInputError(path, "", std::string("cannot write file: ") + std::strerror(err));
  }
}

}  // namespace cannula
