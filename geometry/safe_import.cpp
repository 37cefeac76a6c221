#include "safe_import.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <new>
#include <sstream>
#include <vector>

#include "cannula/core/error.h"
#include "file_check.h"

// Sanitizers reserve terabytes of address space: no RLIMIT_AS under them.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define CANNULA_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
#define CANNULA_SANITIZED 1
#endif
#endif

// Set by sanitizers (and libFuzzer, which dumps the input when one fires).
extern "C" void __sanitizer_set_death_callback(void (*callback)(void)) __attribute__((weak));

namespace cannula::geometry::detail {

namespace {

constexpr std::uint64_t kUint32Max = std::numeric_limits<std::uint32_t>::max();
// Longest PLY or OFF header read before its counts (comments included).
constexpr std::size_t kMaxHeaderBytes = 1 << 20;

std::string readPrefix(const std::string& path, std::size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes(n, '\0');
  in.read(&bytes[0], static_cast<std::streamsize>(n));
  bytes.resize(static_cast<std::size_t>(std::max<std::streamsize>(in.gcount(), 0)));
  return bytes;
}

// A header count: decimal digits only, at most 2^32 - 1 (assimp's counts are
// 32-bit and wrap silently), or false.
bool parseCount(const std::string& s, std::uint64_t& value) {
  if (s.empty() || s.size() > 20) return false;
  value = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return false;
    value = value * 10 + static_cast<std::uint64_t>(c - '0');
    if (value > kUint32Max) return false;
  }
  return true;
}

// assimp 5's STL reader takes a file as binary when 84 + 50 n == size in
// 32-bit arithmetic (so a count near 2^31 wraps to a small size and then
// allocates billions of vertices), else as ASCII when it starts with "solid".
void checkStl(const std::string& path, std::uint64_t size) {
  const std::string head = readPrefix(path, 84);
  const std::size_t text = head.find_first_not_of(" \t\r\n\f\v");
  const bool ascii = text != std::string::npos && head.compare(text, 5, "solid") == 0;
  if (size < 84) {
    if (ascii) return;
    throwInputError(path, "",
                    "not an STL file: " + std::to_string(size) +
                        " bytes, shorter than a binary STL's 84-byte header and not an ASCII STL "
                        "(\"solid ...\")");
  }
  std::uint32_t count = 0;
  std::memcpy(&count, head.data() + 80, sizeof count);  // little-endian, as the format
  const std::uint64_t expected = 84 + 50 * static_cast<std::uint64_t>(count);
  if (expected == size) return;
  const bool wraps = static_cast<std::uint32_t>(expected) == size;
  if (ascii && !wraps) return;
  throwInputError(path, "",
                  "the binary STL header says " + std::to_string(count) +
                      " triangles, which take 84 + 50 * " + std::to_string(count) + " = " +
                      std::to_string(expected) + " bytes, but the file has " +
                      std::to_string(size) + " bytes");
}

std::vector<std::string> words(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

// Bytes of a PLY scalar type, 0 when unknown.
std::uint64_t plyTypeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32")
    return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::uint64_t values = 0;       // properties (a list counts as its length field)
  std::uint64_t fixed_bytes = 0;  // binary: scalars and list length fields
  int line = 0;
};

void checkPly(const std::string& path, std::uint64_t size) {
  const std::string head =
      readPrefix(path, static_cast<std::size_t>(std::min<std::uint64_t>(size, kMaxHeaderBytes)));
  std::size_t pos = 0;
  int number = 0;
  bool ascii = false, have_format = false;
  std::vector<PlyElement> elements;
  auto fail = [&](const std::string& what) {
    throwInputError(path, "line " + std::to_string(number), what);
  };
  while (true) {
    const std::size_t end = head.find('\n', pos);
    if (end == std::string::npos) {
      if (head.size() >= kMaxHeaderBytes)
        throwInputError(path, "", "no end_header in the first 1 MiB: not a PLY header");
      throwInputError(path, "", "the PLY header has no end_header line");
    }
    const std::vector<std::string> w = words(head.substr(pos, end - pos));
    pos = end + 1;
    ++number;
    if (number == 1) {
      if (w.empty() || w[0] != "ply") return;  // not PLY: assimp says what it is not
      continue;
    }
    if (w.empty() || w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "end_header") break;
    if (w[0] == "format") {
      if (w.size() < 2)
        fail("expected \"format ascii|binary_little_endian|binary_big_endian 1.0\"");
      if (w[1] == "ascii") {
        ascii = true;
      } else if (w[1] != "binary_little_endian" && w[1] != "binary_big_endian") {
        fail("unknown PLY format \"" + w[1] + "\"");
      }
      have_format = true;
    } else if (w[0] == "element") {
      if (w.size() == 3 && w[1] == "TextureFile") continue;  // assimp's extension, no count
      PlyElement e;
      if (w.size() < 3 || !parseCount(w[2], e.count))
        fail("expected \"element NAME COUNT\" with a count below 2^32");
      e.name = w[1];
      e.line = number;
      elements.push_back(e);
    } else if (w[0] == "property") {
      if (elements.empty()) fail("a property before any element");
      PlyElement& e = elements.back();
      const bool list = w.size() >= 2 && w[1] == "list";
      const std::uint64_t bytes =
          list ? (w.size() >= 5 ? plyTypeSize(w[2]) : 0) : (w.size() >= 3 ? plyTypeSize(w[1]) : 0);
      if (bytes == 0 || (list && plyTypeSize(w[3]) == 0))
        fail("expected \"property TYPE NAME\" or \"property list TYPE TYPE NAME\" with PLY types");
      ++e.values;
      e.fixed_bytes += bytes;
    }
  }
  if (!have_format) throwInputError(path, "", "the PLY header has no format line");
  // What the elements need at least: binary sizes, or in ASCII one line per
  // element of values each followed by a space or newline (the last newline
  // of the file may be missing).
  std::uint64_t left = size - pos;
  for (const PlyElement& e : elements) {
    const std::uint64_t each = ascii ? std::max<std::uint64_t>(1, 2 * e.values) : e.fixed_bytes;
    const std::uint64_t slack = ascii ? 1 : 0;
    checkCountFits(path, "line " + std::to_string(e.line), e.count, each, left,
                   e.name + " elements", slack);
    left -= std::min(left, e.count * each);
  }
}

// OFF: "[ST][C][N][4][n]OFF", for nOFF a dimension, then the vertex, face and
// edge counts ('#' starts a comment); assimp also takes a file without the
// keyword. Then one line per vertex and per face.
void checkOff(const std::string& path, std::uint64_t size) {
  const std::string head =
      readPrefix(path, static_cast<std::size_t>(std::min<std::uint64_t>(size, kMaxHeaderBytes)));
  std::size_t pos = 0;
  auto token = [&](std::string& t) {
    while (pos < head.size()) {
      if (head[pos] == '#') {
        while (pos < head.size() && head[pos] != '\n') ++pos;
      } else if (std::isspace(static_cast<unsigned char>(head[pos]))) {
        ++pos;
      } else {
        break;
      }
    }
    const std::size_t begin = pos;
    while (pos < head.size() && !std::isspace(static_cast<unsigned char>(head[pos])) &&
           head[pos] != '#')
      ++pos;
    t = head.substr(begin, pos - begin);
    return !t.empty();
  };
  std::string t;
  if (!token(t)) return;  // empty: assimp says so
  std::uint64_t dims = 3;
  std::string vertices, faces;
  const std::size_t off = t.rfind("OFF");
  if (off != std::string::npos && off + 3 == t.size()) {
    const std::string prefix = t.substr(0, off);
    if (prefix.find_first_not_of("STCN4n") != std::string::npos) return;  // assimp refuses it
    if (prefix.find('n') != std::string::npos) {
      std::string d;
      if (!token(d) || !parseCount(d, dims) || dims < 1 || dims > 3) return;
    }
    if (!token(vertices)) return;
  } else {
    vertices = t;
  }
  std::uint64_t nv = 0, nf = 0;
  if (!token(faces)) return;
  if (!parseCount(vertices, nv) || !parseCount(faces, nf)) {
    const bool digits = !vertices.empty() && !faces.empty() &&
                        vertices.find_first_not_of("0123456789") == std::string::npos &&
                        faces.find_first_not_of("0123456789") == std::string::npos;
    if (digits) throwInputError(path, "header", "a vertex or face count of 2^32 or more");
    return;  // not counts: assimp says the header is invalid
  }
  std::uint64_t left = size - pos;
  checkCountFits(path, "", nv, 2 * dims, left, "vertices", 1);
  left -= std::min(left, nv * 2 * dims);
  checkCountFits(path, "", nf, 2, left, "faces", 1);
}

// --- the forked import -------------------------------------------------------

bool writeAll(int fd, const void* data, std::size_t n) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}

// The child's limit on its address space: what it has now plus `extra`
// (at most the machine's memory), so a runaway allocation fails
// (std::bad_alloc, reported) instead of taking the machine's memory and
// waking the kernel's OOM killer.
void limitMemory(std::uint64_t extra) {
#ifndef CANNULA_SANITIZED
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page <= 0) return;
  const std::uint64_t physical =
      static_cast<std::uint64_t>(pages) * static_cast<std::uint64_t>(page);
  if (extra == 0 || extra > physical) extra = physical;
  std::uint64_t current = 0;
  if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
    unsigned long long vm = 0;
    if (std::fscanf(f, "%llu", &vm) == 1) current = vm * static_cast<std::uint64_t>(page);
    std::fclose(f);
  }
  const rlim_t limit = static_cast<rlim_t>(current + extra);
  rlimit r{};
  if (::getrlimit(RLIMIT_AS, &r) != 0) return;
  if (r.rlim_cur != RLIM_INFINITY && r.rlim_cur <= limit) return;
  r.rlim_cur = limit;
  ::setrlimit(RLIMIT_AS, &r);
#else
  (void)extra;
#endif
}

// Everything the child does after fork(): the work, its answer (a tag, a
// length, the bytes) to `out`, a byte down `done` when that is another file
// (the parent need not wait for this process's teardown), then _exit
// without running the parent's atexit handlers or flushing its stdio.
[[noreturn]] void childMain(int out, int done, int capture,
                            const std::function<std::string()>& work, std::uint64_t memory_bytes) {
  if (capture >= 0) {
    ::dup2(capture, STDOUT_FILENO);
    ::dup2(capture, STDERR_FILENO);
  }
  // The parent's crash handlers (a fuzzer's, a sanitizer's) are not for the
  // child: its crash is reported by the parent, as bad input.
  for (int sig : {SIGSEGV, SIGBUS, SIGABRT, SIGFPE, SIGILL}) ::signal(sig, SIG_DFL);
  if (__sanitizer_set_death_callback != nullptr) __sanitizer_set_death_callback(nullptr);
  limitMemory(memory_bytes);
  char tag = 'R';
  std::string answer;
  try {
    answer = work();
  } catch (const InputError& e) {
    tag = 'E';
    answer = e.what();
  } catch (const std::bad_alloc&) {
    tag = 'X';
    answer = "out of memory: more than the import may take (corrupt counts or sizes?)";
  } catch (const std::exception& e) {
    tag = 'X';
    answer = e.what();
  } catch (...) {
    tag = 'X';
    answer = "unknown exception";
  }
  const std::uint64_t n = answer.size();
  bool ok = writeAll(out, &tag, 1) && writeAll(out, &n, sizeof n) &&
            writeAll(out, answer.data(), answer.size());
  if (ok && done != out) ok = writeAll(done, "D", 1);
  ::_exit(ok ? 0 : 3);
}

// A file's whole content from its start (pread: the child moved the shared offset).
std::string readAll(int fd) {
  struct stat st {};
  std::string out;
  if (::fstat(fd, &st) != 0 || st.st_size <= 0) return out;
  out.resize(static_cast<std::size_t>(st.st_size));
  std::size_t done = 0;
  while (done < out.size()) {
    const ssize_t n = ::pread(fd, &out[done], out.size() - done, static_cast<off_t>(done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  out.resize(done);
  return out;
}

// The last non-empty line the child printed, shortened.
std::string lastLine(std::FILE* capture) {
  if (capture == nullptr) return "";
  std::string text;
  std::fflush(capture);
  if (std::fseek(capture, 0, SEEK_END) != 0) return "";
  const long end = std::ftell(capture);
  const long from = std::max(0L, end - 4096);
  std::fseek(capture, from, SEEK_SET);
  char buf[4096];
  const std::size_t n = std::fread(buf, 1, sizeof buf, capture);
  text.assign(buf, n);
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
  const auto nl = text.find_last_of('\n');
  if (nl != std::string::npos) text = text.substr(nl + 1);
  if (text.size() > 240) text = text.substr(0, 240) + "...";
  return text;
}

std::string describeDeath(int status) {
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    const char* name = ::strsignal(sig);
    return "killed by signal " + std::to_string(sig) + (name ? std::string(" (") + name + ")" : "");
  }
  if (WIFEXITED(status)) return "exited with status " + std::to_string(WEXITSTATUS(status));
  return "ended abnormally";
}

}  // namespace

void checkMeshHeader(const std::string& path, std::uint64_t size) {
  const std::string ext = detail::lowerExtension(path);
  if (ext == "stl") checkStl(path, size);
  if (ext == "ply") checkPly(path, size);
  if (ext == "off") checkOff(path, size);
}

std::string runIsolated(const std::string& file, const std::string& what,
                        const std::function<std::string()>& work, const IsolationLimits& limits) {
  const double timeout_s = limits.timeout_s;
  // The pipe tells when the answer is complete (a byte) or the child is gone
  // (end of file); the answer goes to an unlinked temporary file, written at
  // once: streamed through the pipe, a 12 MB mesh cost some 200 ms of
  // hand-overs on a busy machine.
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) return work();
  std::FILE* capture = std::tmpfile();
  std::FILE* answer_file = std::tmpfile();
  std::fflush(nullptr);  // nothing buffered is written twice
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    if (capture) std::fclose(capture);
    if (answer_file) std::fclose(answer_file);
    return work();
  }
  if (pid == 0) {
    ::close(fds[0]);
    childMain(answer_file ? ::fileno(answer_file) : fds[1], fds[1],
              capture ? ::fileno(capture) : -1, work, limits.memory_bytes);
  }
  ::close(fds[1]);

  // Read the pipe until the child's byte saying its answer is written (or,
  // when no temporary file could be made, the answer itself until the child
  // closes it) or the time is up.
  using Clock = std::chrono::steady_clock;
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double>(std::min(timeout_s, 1e6)));
  std::string data;
  bool timed_out = false;
  std::vector<char> buf(1 << 16);
  while (true) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{fds[0], POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(std::min<long long>(left.count(), 1 << 30)));
    if (r < 0 && errno == EINTR) continue;
    if (r == 0) {
      timed_out = true;
      break;
    }
    const ssize_t n = ::read(fds[0], buf.data(), buf.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0 || answer_file) break;
    data.append(buf.data(), static_cast<std::size_t>(n));
  }
  if (timed_out) ::kill(pid, SIGKILL);
  ::close(fds[0]);
  if (answer_file) {
    if (!timed_out) data = readAll(::fileno(answer_file));
    std::fclose(answer_file);
  }
  int status = 0;
  pid_t waited;
  do {
    waited = ::waitpid(pid, &status, 0);
  } while (waited < 0 && errno == EINTR);
  const std::string printed = lastLine(capture);
  if (capture) std::fclose(capture);

  std::uint64_t n = 0;
  const bool complete = data.size() >= 1 + sizeof n && (std::memcpy(&n, data.data() + 1, sizeof n),
                                                        data.size() == 1 + sizeof n + n);
  // waitpid fails (ECHILD) when the process ignores SIGCHLD; a complete
  // answer is then taken as it is.
  const bool exited_ok = waited < 0 || (WIFEXITED(status) && WEXITSTATUS(status) == 0);
  if (!timed_out && complete && exited_ok) {
    const char tag = data[0];
    data.erase(0, 1 + sizeof n);  // in place: the answer may be large
    if (tag == 'R') return data;
    if (tag == 'E') throw InputError(data);
    throwInputError(file, "", what + ": " + data);
  }
  std::string why;
  if (timed_out) {
    std::ostringstream s;
    s << "the importer did not finish within " << timeout_s << " s";
    why = s.str();
  } else {
    why = "the importer crashed (" +
          (waited < 0 ? std::string("ended without an answer") : describeDeath(status));
    if (!printed.empty()) why += ": " + printed;
    why += ")";
  }
  throwInputError(file, "", what + ": " + why);
}

}  // namespace cannula::geometry::detail
