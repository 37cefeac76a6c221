// libFuzzer entry of one target (CANNULA_FUZZ_TARGET, set per executable by
// tests/fuzz/CMakeLists.txt). An input is a finding when it crashes, hangs,
// leaks, trips a sanitizer, or ends in anything but a clean return or a
// one-line InputError naming the file (see fuzz_targets.h). Environment:
// CANNULA_FUZZ_VERBOSE=1 keeps cannula's own stderr (warnings), which is
// otherwise silenced; CANNULA_FUZZ_LENIENT=1 accepts any exception, to look
// past known non-InputError findings for crashes.
//
// The mesh reader imports through assimp in a forked child (safe_import.h),
// whose crash becomes a clean InputError: the product's isolation working.
// The child inherits libFuzzer's crash handlers, which would write a crash
// artifact for it, so a fork handler takes them back in the child, and caps
// the child's address space 1.5 GiB above what it has (a sanitized child
// has no cap of its own; without one an importer asking for 16 GB would
// take the machine's memory, and libFuzzer's malloc limit would report the
// child's allocation as the parent's out-of-memory). The number of imports
// that died in their child is printed at exit.
#include <fcntl.h>
#include <pthread.h>
#include <sanitizer/common_interface_defs.h>
#include <sys/resource.h>
#include <unistd.h>

#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>

#include "fuzz_targets.h"

#ifndef CANNULA_FUZZ_TARGET
#error "CANNULA_FUZZ_TARGET must name the target"
#endif

namespace {

bool envSet(const char* name) {
  const char* v = std::getenv(name);
  return v && *v && std::strcmp(v, "0") != 0;
}

bool g_lenient = false;
long g_isolated_deaths = 0;

// The process's address space in bytes (/proc/self/statm, first field in
// pages), read with async-signal-safe calls only: this runs after fork().
unsigned long long addressSpaceBytes() {
  const int fd = open("/proc/self/statm", O_RDONLY);
  if (fd < 0) return 0;
  char buf[64];
  const ssize_t n = read(fd, buf, sizeof buf - 1);
  close(fd);
  unsigned long long pages = 0;
  for (ssize_t i = 0; i < n && buf[i] >= '0' && buf[i] <= '9'; ++i)
    pages = 10 * pages + (buf[i] - '0');
  return pages * static_cast<unsigned long long>(sysconf(_SC_PAGESIZE));
}

// In a forked child: die as the child would without libFuzzer, within a
// memory cap below libFuzzer's malloc limit (2 GB).
void resetCrashHandlersInChild() {
  __sanitizer_set_death_callback(nullptr);
  for (int sig : {SIGABRT, SIGBUS, SIGFPE, SIGILL}) std::signal(sig, SIG_DFL);
  if (const unsigned long long now = addressSpaceBytes(); now > 0) {
    const rlim_t cap = static_cast<rlim_t>(now + (3ull << 29));
    const rlimit r{cap, cap};
    setrlimit(RLIMIT_AS, &r);
  }
}

void printIsolatedDeaths() {
  if (g_isolated_deaths > 0)
    std::fprintf(stderr,
                 "cannula fuzz %s: %ld imports died in their isolated child (clean errors)\n",
                 CANNULA_FUZZ_TARGET, g_isolated_deaths);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (!cannula::fuzz::isTarget(CANNULA_FUZZ_TARGET)) {
    std::fprintf(stderr, "unknown fuzz target %s\n", CANNULA_FUZZ_TARGET);
    std::abort();
  }
  if (!envSet("CANNULA_FUZZ_VERBOSE")) {
    // cannula warns through std::cerr (unknown keys, open meshes): millions
    // of lines otherwise. libFuzzer and the sanitizers write to fd 2 directly.
    std::cerr.rdbuf(nullptr);
    std::clog.rdbuf(nullptr);
  }
  g_lenient = envSet("CANNULA_FUZZ_LENIENT");
  pthread_atfork(nullptr, nullptr, resetCrashHandlersInChild);
  std::atexit(printIsolatedDeaths);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const cannula::fuzz::Result r = cannula::fuzz::runInput(CANNULA_FUZZ_TARGET, data, size);
  if (r.outcome == cannula::fuzz::Outcome::kInputError &&
      r.message.find("the importer crashed") != std::string::npos)
    ++g_isolated_deaths;
  if (g_lenient && r.outcome != cannula::fuzz::Outcome::kAccepted) return 0;
  const std::string bad = cannula::fuzz::verdict(r);
  if (!bad.empty()) {
    std::fprintf(stderr, "cannula fuzz %s: %s\n", CANNULA_FUZZ_TARGET, bad.c_str());
    std::abort();
  }
  return 0;
}
