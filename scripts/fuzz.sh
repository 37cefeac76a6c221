#!/usr/bin/env bash
# Builds the libFuzzer targets (clang-14, ASan + UBSan, tests/fuzz) in
# build-fuzz and fuzzes each for a bounded time; prints per target the
# executions, the corpus size and the crashes, and exits 1 when any target
# crashed, hung, leaked, ran out of memory or tripped a sanitizer (its input
# is then in build-fuzz/artifacts/<target>/). See docs/robustness.md.
#
#   bash scripts/fuzz.sh [TARGET...]     (default: every target)
#
# Environment:
#   FUZZ_SECONDS     seconds per target (default 30)
#   FUZZ_JOBS        targets fuzzed at once (default: the number of cores)
#   FUZZ_KEEP_GOING  1: go on after a finding (libFuzzer -fork=1 with
#                    -ignore_crashes/-ignore_timeouts/-ignore_ooms), to
#                    collect several findings per target in one run
#   FUZZ_BUILD_DIR   build folder (default build-fuzz)
#   FUZZ_RUNS        "fixed": a reproducible campaign instead of a timed one,
#                    as CI runs it: libFuzzer -seed=FUZZ_SEED (default 1) and
#                    a fixed number of inputs per target (fixed_runs below,
#                    scaled by FUZZ_RUNS_SCALE, default 1), starting from the
#                    generated seeds only (a fresh corpus each run), so the
#                    same code fuzzes the same inputs on every machine and a
#                    finding reproduces. FUZZ_SECONDS (default 300 then) only
#                    caps a target that runs far slower than expected.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${FUZZ_BUILD_DIR:-$top/build-fuzz}
fixed=0
[ "${FUZZ_RUNS:-}" = fixed ] && fixed=1
[ -n "${FUZZ_RUNS:-}" ] && [ "$fixed" = 0 ] && { echo "fuzz.sh: FUZZ_RUNS must be 'fixed' or unset" >&2; exit 2; }
if [ "$fixed" = 1 ]; then seconds=${FUZZ_SECONDS:-300}; else seconds=${FUZZ_SECONDS:-30}; fi
fuzz_seed=${FUZZ_SEED:-1}
runs_scale=${FUZZ_RUNS_SCALE:-1}
jobs=${FUZZ_JOBS:-$(nproc)}
keep_going=${FUZZ_KEEP_GOING:-0}
all_targets=(scene_parse scene_plan mesh_stl mesh_ply mesh_off mesh_obj mesh_vtk mesh_vtp
             tetmesh_tetgen tetmesh_msh tetmesh_vtk tetmesh_vtu octree_bt octree_ot
             points_ply points_xyz labelmap_nii labelmap_niigz labelmap_nrrd labelmap_mha)
if [ $# -gt 0 ]; then targets=("$@"); else targets=("${all_targets[@]}"); fi

cxx=${FUZZ_CXX:-clang++-14}
command -v "$cxx" >/dev/null || { echo "fuzz.sh: $cxx not found (apt-get install clang-14 libclang-rt-14-dev)" >&2; exit 2; }
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
flags="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
start=$SECONDS
cmake -S "$top" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER="$cxx" \
  -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1" \
  -DCANNULA_BUILD_FUZZ=ON -DCANNULA_BUILD_PYTHON=OFF "${launcher[@]}" >/dev/null
cmake --build "$build" -j "$(nproc)" --target cannula_fuzz_seeds \
  $(printf 'fuzz_%s ' "${targets[@]}") >"$build/build.log" 2>&1 ||
  { tail -40 "$build/build.log" >&2; echo "fuzz.sh: build failed ($build/build.log)" >&2; exit 2; }
echo "fuzz.sh: built ${#targets[@]} targets in $((SECONDS - start)) s"

# Seeds are regenerated every run (deterministic); the corpus accumulates
# across runs in build-fuzz/corpus/<target>.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export TMPDIR="$build/tmp"
rm -rf "$build/seeds" "$TMPDIR"
mkdir -p "$TMPDIR"
"$build/tests/fuzz/cannula_fuzz_seeds" "$build/seeds" >/dev/null

# Inputs per target of a fixed campaign: about 30 s each on one core of the
# CI machine (the assimp mesh targets import every input in a forked child;
# the VTK ones are read in process, by our own reader; ITK reads the label
# volumes in a forked child too).
fixed_runs() {
  case $1 in
    scene_parse) echo 40000 ;;
    scene_plan) echo 5000 ;;
    mesh_vtk | mesh_vtp) echo 12000 ;;
    mesh_*) echo 300 ;;
    tetmesh_*) echo 12000 ;;
    octree_*) echo 20000 ;;
    points_*) echo 20000 ;;
    labelmap_*) echo 300 ;;
  esac
}

fuzz_one() {
  local t=$1 corpus="$build/corpus/$1" art="$build/artifacts/$1" log="$build/logs/$1.log"
  local extra=() dict
  if [ "$fixed" = 1 ]; then
    corpus="$build/corpus-fixed/$1"
    rm -rf "$corpus"
    extra=(-seed="$fuzz_seed" -runs=$(( $(fixed_runs "$t") * runs_scale )))
  fi
  mkdir -p "$corpus" "$art" "$build/logs"
  [ "$keep_going" = 1 ] && extra+=(-fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1)
  case $t in
    scene_*) dict=scene ;;
    mesh_*) dict=${t#mesh_} ;;
    tetmesh_*) dict=${t#tetmesh_} ;;
    octree_*) dict=octree ;;
    points_*) dict=${t#points_} ;;
    labelmap_*) dict=${t#labelmap_} ;;
  esac
  [ -f "$top/tests/fuzz/dictionaries/$dict.dict" ] && extra+=(-dict="$top/tests/fuzz/dictionaries/$dict.dict")
  local code=0
  "$build/tests/fuzz/fuzz_$t" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 \
    -print_final_stats=1 -print_funcs=0 -artifact_prefix="$art/" "${extra[@]}" \
    "$corpus" "$build/seeds/corpus/$t" >"$log" 2>&1 || code=$?
  echo "$code" >"$build/logs/$t.code"
}

start=$SECONDS
running=0
for t in "${targets[@]}"; do
  [ -x "$build/tests/fuzz/fuzz_$t" ] || { echo "fuzz.sh: unknown target $t" >&2; exit 2; }
  rm -rf "$build/artifacts/$t"
  fuzz_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then wait -n || true; running=$((running - 1)); fi
done
wait || true

status=0
printf '%-16s %12s %10s %8s %s\n' target executions corpus crashes notes
for t in "${targets[@]}"; do
  log="$build/logs/$t.log"
  code=$(cat "$build/logs/$t.code" 2>/dev/null || echo "?")
  corpus="$build/corpus/$t"
  [ "$fixed" = 1 ] && corpus="$build/corpus-fixed/$t"
  files=$(find "$corpus" -type f | wc -l)
  kib=$(du -sk "$corpus" | cut -f1)
  artifacts=$(find "$build/artifacts/$t" -type f \( -name 'crash-*' -o -name 'timeout-*' \
              -o -name 'oom-*' -o -name 'leak-*' \) | wc -l)
  notes=""
  if [ "$keep_going" = 1 ]; then
    # -fork mode: the last status line counts every job's executions and findings.
    last=$(grep -oE '#[0-9]+: cov: .* oom/timeout/crash: [0-9]+/[0-9]+/[0-9]+' "$log" | tail -1 || true)
    execs=$(echo "$last" | grep -oE '^#[0-9]+' | tr -d '#' || true)
    crashes=$(echo "$last" | grep -oE '[0-9]+/[0-9]+/[0-9]+$' | awk -F/ '{print $1 + $2 + $3}' || true)
    if [ -z "$crashes" ]; then crashes="?"; else notes="oom/timeout/crash ${last##* }"; fi
  else
    execs=$( (grep -o 'stat::number_of_executed_units: [0-9]*' "$log" || true) | awk '{s += $2} END {print s + 0}')
    crashes=0
    if [ "$code" != 0 ]; then crashes=$((artifacts > 0 ? artifacts : 1)); fi
  fi
  if [ "$crashes" != 0 ] || [ "$code" != 0 ]; then
    status=1
    notes="exit $code; $notes $(grep -m1 -E '^(==[0-9]+==.*ERROR|SUMMARY|cannula fuzz|.*runtime error)' "$log" | cut -c1-100 || true)"
  fi
  isolated=$( (grep -oE '[0-9]+ imports died in their isolated child' "$log" || true) | awk '{s += $1} END {print s + 0}')
  if [ "$isolated" != 0 ]; then notes="$notes (importer deaths isolated: $isolated)"; fi
  if [ "$fixed" = 1 ] && [ "$code" = 0 ] &&
     ! grep -q "^Done $(( $(fixed_runs "$t") * runs_scale )) runs" "$log"; then
    notes="$notes (stopped by the ${seconds} s cap before its fixed runs: not reproducible)"
  fi
  if [ "$code" = 0 ] && [ "$keep_going" != 1 ] && [ "$artifacts" -gt 0 ]; then
    notes="$notes ($artifacts artifacts from isolated children, not findings)"
  fi
  printf '%-16s %12s %10s %8s %s\n' "$t" "${execs:-0}" "$files (${kib} KiB)" "$crashes" "$notes"
done
if [ "$fixed" = 1 ]; then
  what="fixed runs (seed $fuzz_seed, at most ${seconds} s each)"
else
  what="${seconds} s each"
fi
echo "fuzz.sh: fuzzed ${#targets[@]} targets for $what in $((SECONDS - start)) s" \
     "(logs: $build/logs, findings: $build/artifacts)"
exit $status
