#!/usr/bin/env bash
# Sanitizer runs (docs/robustness.md), each in its own build folder:
#   asan: the whole test suite (but the Slurm test, label slurm) built with
#         gcc -fsanitize=address,undefined
#         -fno-sanitize-recover=undefined (build-asan), run by ctest;
#   tsan: the threaded tests built with gcc -fsanitize=thread (build-tsan):
#         every test of test_geometry that builds a distance field or
#         queries from threads, the planner's thread-count, mesh and octree
#         scene tests, test_batch and test_regression, then
#         `cannula batch SCENE --threads 2` on a scene with a mesh, a
#         tetmesh, an octree and spheres (tests/fuzz seeds' batch-mixed.json).
# Prints tests passed and every sanitizer report (findings), and exits 1
# when a test failed or any report was written. Nothing in cannula's code is
# suppressed; tests/fuzz/sanitizers/ holds the suppressions for third-party
# libraries, each documented.
#
#   bash scripts/sanitize.sh [asan] [tsan]     (default: both)
#
# Environment: SANITIZE_ASAN_TESTS, a ctest -R regex to run a subset of the
# suite under ASan (default: everything).
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
supp="$top/tests/fuzz/sanitizers"
if [ $# -gt 0 ]; then runs=("$@"); else runs=(asan tsan); fi
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
jobs=$(nproc)
status=0

# No Python module (CANNULA_BUILD_PYTHON=OFF): an instrumented extension
# loads only into a Python run with the sanitizer runtime in LD_PRELOAD, and
# its pytest runs in the plain build (scripts/test.sh) only.
configure() {  # build-dir, sanitizer flags
  cmake -S "$top" -B "$1" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS="$2" \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DCANNULA_BUILD_PYTHON=OFF "${launcher[@]}" >/dev/null
}

build() {  # build-dir, targets...
  local dir=$1
  shift
  local args=()
  for t in "$@"; do args+=(--target "$t"); done
  cmake --build "$dir" -j "$jobs" "${args[@]}" >"$dir/build.log" 2>&1 ||
    { tail -40 "$dir/build.log" >&2; echo "sanitize.sh: build failed ($dir/build.log)" >&2; exit 2; }
}

# Prints the reports under $1 (one file per process that wrote one) and
# returns 1 when there is any.
findings() {
  local logs=$1 n
  n=$(find "$logs" -type f | wc -l)
  if [ "$n" -eq 0 ]; then
    echo "  findings: 0"
    return 0
  fi
  echo "  findings: $n reports (in $logs):"
  for f in $(find "$logs" -type f | sort); do
    echo "  --- $f"
    grep -m1 -E 'ERROR: (Address|Leak|Thread)Sanitizer|WARNING: ThreadSanitizer|runtime error' "$f" |
      sed 's/^/    /'
    grep -m1 -E '^SUMMARY' "$f" | sed 's/^/    /'
  done
  return 1
}

run_asan() {
  local dir="$top/build-asan" start=$SECONDS
  configure "$dir" "-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
  build "$dir" all
  echo "sanitize.sh asan: built in $((SECONDS - start)) s"
  local logs="$dir/sanitizer-logs"
  rm -rf "$logs"
  mkdir -p "$logs"
  start=$SECONDS
  # Not the Slurm test (label slurm): it starts Debian's daemons and runs
  # cannula batch under them, whose code test_cli_batch covers here already.
  local filter=(-LE slurm)
  [ -n "${SANITIZE_ASAN_TESTS:-}" ] && filter+=(-R "$SANITIZE_ASAN_TESTS")
  local code=0
  (cd "$dir" &&
    ASAN_OPTIONS="detect_leaks=1:log_path=$logs/asan:suppressions=$supp/asan.supp" \
    LSAN_OPTIONS="suppressions=$supp/lsan.supp" \
    UBSAN_OPTIONS="print_stacktrace=1:log_path=$logs/ubsan" \
    ctest -j "$jobs" --timeout 1800 "${filter[@]}" >"$dir/ctest.log" 2>&1) || code=$?
  echo "sanitize.sh asan: ctest in $((SECONDS - start)) s:" \
       "$(grep -E 'tests passed' "$dir/ctest.log" || echo 'no summary')"
  awk '/tests FAILED:/ {f = 1; next} f && /^[ \t]+[0-9]+ - / {print "  failed: " $0}' "$dir/ctest.log"
  findings "$logs" || code=1
  [ "$code" -eq 0 ] || status=1
}

run_tsan() {
  local dir="$top/build-tsan" start=$SECONDS
  configure "$dir" "-fsanitize=thread -fno-omit-frame-pointer"
  build "$dir" test_geometry test_planner test_batch test_regression cannula cannula_fuzz_seeds
  echo "sanitize.sh tsan: built in $((SECONDS - start)) s"
  local logs="$dir/sanitizer-logs"
  rm -rf "$logs" "$dir/tsan-run"
  mkdir -p "$logs" "$dir/tsan-run"
  export TSAN_OPTIONS="halt_on_error=0:second_deadlock_stack=1:log_path=$logs/tsan:suppressions=$supp/tsan.supp"
  start=$SECONDS
  local code=0 failed=0 passed=0
  step() {  # name, command...
    local name=$1 s=$SECONDS
    shift
    if "$@" >"$dir/tsan-run/$name.log" 2>&1; then
      passed=$((passed + 1))
      echo "  $name: passed ($((SECONDS - s)) s)"
    else
      failed=$((failed + 1))
      echo "  $name: FAILED ($((SECONDS - s)) s, $dir/tsan-run/$name.log)"
    fi
  }
  local t="$dir/tests"
  step geometry "$t/test_geometry" --gtest_filter='*Thread*:*DistanceField*:FieldOverflow.*'
  step planner "$t/test_planner" \
    --gtest_filter='*ThreadCount*:*Threads*:MeshScenes*:OctreeScenes*:*DistanceField*'
  step batch "$t/test_batch"
  step regression "$t/test_regression"
  "$t/fuzz/cannula_fuzz_seeds" "$dir/tsan-run/seeds" >/dev/null
  step cli-batch "$dir/cannula" batch "$dir/tsan-run/seeds/samples/batch-mixed.json" --threads 2 \
    -o "$dir/tsan-run/batch.jsonl"
  unset TSAN_OPTIONS
  echo "sanitize.sh tsan: $passed passed, $failed failed in $((SECONDS - start)) s"
  [ "$failed" -eq 0 ] || code=1
  findings "$logs" || code=1
  [ "$code" -eq 0 ] || status=1
}

for r in "${runs[@]}"; do
  case $r in
    asan) run_asan ;;
    tsan) run_tsan ;;
    *) echo "sanitize.sh: unknown run $r (asan or tsan)" >&2; exit 2 ;;
  esac
done
exit $status
