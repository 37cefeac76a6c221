// Replays fuzz inputs through the fuzz targets' entry functions, as a ctest
// test of the normal build: `cannula_fuzz_regression [--target NAME] ROOT...`
// feeds every file under ROOT/<target>/ (every target of fuzz_targets.h, or
// only NAME) and requires each to end in a clean return or a one-line
// InputError naming the file. Each input runs in a forked child, so a crash,
// an abort or a hang (CANNULA_FUZZ_TIMEOUT seconds, default 120) fails that
// input only and the others still run; outside sanitizer builds the child's
// address space is capped (CANNULA_FUZZ_MEMORY_MB, default 4096) so that
// exhausting memory is a failure too, not a swapping machine.
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "fuzz_targets.h"

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define CANNULA_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define CANNULA_SANITIZED 1
#endif
#endif

namespace fs = std::filesystem;
using cannula::fuzz::Outcome;

namespace {

long envNumber(const char* name, long fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const long n = std::strtol(v, &end, 10);
  return end && *end == '\0' && n > 0 ? n : fallback;
}

std::string readAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Exit codes of the child: 0 accepted, 1 clean InputError, 2 wrong outcome;
// the message (or what is wrong) goes down `out`.
[[noreturn]] void child(const std::string& target, const std::string& bytes, long timeout_s,
                        long memory_mb, int out) {
  alarm(static_cast<unsigned>(timeout_s));
#ifndef CANNULA_SANITIZED
  const rlim_t limit = static_cast<rlim_t>(memory_mb) << 20;
  const rlimit rl{limit, limit};
  setrlimit(RLIMIT_AS, &rl);
#else
  (void)memory_mb;
#endif
  const cannula::fuzz::Result r = cannula::fuzz::runInput(
      target, reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  const std::string bad = cannula::fuzz::verdict(r);
  const std::string& say = bad.empty() ? r.message : bad;
  for (std::size_t done = 0; done < say.size();) {
    const ssize_t n = write(out, say.data() + done, say.size() - done);
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  close(out);
  // exit, not _exit: the leak checks run.
  std::exit(!bad.empty() ? 2 : r.outcome == Outcome::kAccepted ? 0 : 1);
}

struct Tally {
  int accepted = 0, rejected = 0, failed = 0;
};

void replay(const std::string& target, const fs::path& file, long timeout_s, long memory_mb,
            Tally& tally) {
  const std::string bytes = readAll(file);
  std::fflush(stdout);
  std::fflush(stderr);
  int fds[2];
  if (pipe(fds) != 0) {
    std::perror("pipe");
    std::exit(3);
  }
  const pid_t pid = fork();
  if (pid < 0) {
    std::perror("fork");
    std::exit(3);
  }
  if (pid == 0) {
    close(fds[0]);
    child(target, bytes, timeout_s, memory_mb, fds[1]);
  }
  close(fds[1]);
  std::string message;
  char buf[4096];
  for (ssize_t n; (n = read(fds[0], buf, sizeof buf)) != 0;) {
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) break;
    message.append(buf, static_cast<std::size_t>(n));
  }
  close(fds[0]);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  std::string what;
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) {
    ++tally.accepted;
    what = "accepted";
  } else if (WIFEXITED(status) && WEXITSTATUS(status) == 1) {
    ++tally.rejected;
    what = "rejected: " + message;
  } else {
    ++tally.failed;
    if (WIFSIGNALED(status) && WTERMSIG(status) == SIGALRM)
      what = "FAILED: no answer in " + std::to_string(timeout_s) + " s (hang)";
    else if (WIFSIGNALED(status))
      what = std::string("FAILED: killed by signal ") + std::to_string(WTERMSIG(status)) + " (" +
             strsignal(WTERMSIG(status)) + ")";
    else if (WEXITSTATUS(status) == 2)
      what = "FAILED: " + message;
    else
      what = "FAILED: exit code " + std::to_string(WEXITSTATUS(status)) + " (a sanitizer report?)";
  }
  std::printf("%s %s: %s\n", target.c_str(), file.string().c_str(), what.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  std::string only;
  std::vector<fs::path> roots;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--target" && i + 1 < argc) {
      only = argv[++i];
      if (!cannula::fuzz::isTarget(only)) {
        std::fprintf(stderr, "unknown target %s\n", only.c_str());
        return 3;
      }
    } else {
      roots.emplace_back(a);
    }
  }
  if (roots.empty()) {
    std::fprintf(stderr, "usage: %s [--target NAME] ROOT...  (inputs in ROOT/<target>/)\n",
                 argv[0]);
    return 3;
  }
  const long timeout_s = envNumber("CANNULA_FUZZ_TIMEOUT", 120);
  const long memory_mb = envNumber("CANNULA_FUZZ_MEMORY_MB", 4096);
  // The children's scratch folders go under one folder removed at the end,
  // even when a child died before removing its own.
  const char* tmp = std::getenv("TMPDIR");
  std::string base = std::string(tmp && *tmp ? tmp : "/tmp") + "/cannula-fuzz-regression-XXXXXX";
  if (!mkdtemp(base.data())) {
    std::perror("mkdtemp");
    return 3;
  }
  setenv("TMPDIR", base.c_str(), 1);
  Tally tally;
  int unknown = 0;
  for (const fs::path& root : roots) {
    std::error_code ec;
    if (!fs::is_directory(root, ec)) {
      std::fprintf(stderr, "%s: not a folder\n", root.string().c_str());
      ++unknown;
      continue;
    }
    std::vector<fs::path> folders;
    for (const auto& e : fs::directory_iterator(root))
      if (e.is_directory()) folders.push_back(e.path());
    std::sort(folders.begin(), folders.end());
    for (const fs::path& folder : folders) {
      const std::string target = folder.filename().string();
      if (!cannula::fuzz::isTarget(target)) {
        std::fprintf(stderr, "%s: not a fuzz target's folder\n", folder.string().c_str());
        ++unknown;
        continue;
      }
      if (!only.empty() && target != only) continue;
      std::vector<fs::path> files;
      for (const auto& e : fs::recursive_directory_iterator(folder))
        if (e.is_regular_file() && e.path().filename().string()[0] != '.')
          files.push_back(e.path());
      std::sort(files.begin(), files.end());
      for (const fs::path& f : files) replay(target, f, timeout_s, memory_mb, tally);
    }
  }
  std::error_code ec;
  fs::remove_all(base, ec);
  std::printf("fuzz regression: %d inputs: %d accepted, %d rejected cleanly, %d failed\n",
              tally.accepted + tally.rejected + tally.failed, tally.accepted, tally.rejected,
              tally.failed);
  return tally.failed > 0 || unknown > 0 ? 1 : 0;
}
