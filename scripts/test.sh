#!/usr/bin/env bash
# The README's second command (and CI's): installs what is missing, checks
# the formatting (scripts/format.sh --check), builds,
# builds the anatomy scenes' data, runs the whole test suite with ctest (the
# anatomy tests required to run), then installs cannula into a scratch
# prefix and builds and runs tests/consumer against it (scripts/consumer-test.sh).
#
#   bash scripts/test.sh [--sanitizers] [--fuzz]
#
# --sanitizers then runs scripts/sanitize.sh (ASan+UBSan of the suite, TSan
# of the threaded tests) and --fuzz scripts/fuzz.sh (every libFuzzer target,
# a fixed reproducible campaign); CI (.ci/run) passes both. Every step runs
# even when an earlier one failed; each prints its time, and the exit code is
# non-zero when any failed. See docs/robustness.md.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
sanitizers=0
fuzz=0
for a in "$@"; do
  case $a in
    --sanitizers) sanitizers=1 ;;
    --fuzz) fuzz=1 ;;
    *) echo "usage: $0 [--sanitizers] [--fuzz]" >&2; exit 2 ;;
  esac
done
failed=()
step() {  # name, command...
  local name=$1 start=$SECONDS
  shift
  echo "== $name"
  if "$@"; then
    echo "== $name: ok in $((SECONDS - start)) s"
  else
    echo "== $name: FAILED in $((SECONDS - start)) s"
    failed+=("$name")
  fi
}
bash "$top/scripts/install-deps.sh"
step format bash "$top/scripts/format.sh" --check
step build bash "$top/scripts/build.sh"
if [ ${#failed[@]} -eq 0 ]; then
  # The anatomy scenes' obstacle files (assets/anatomy/build.sh, ~30 s) so
  # that their tests run instead of skipping; with CANNULA_REQUIRE_ANATOMY a
  # missing file fails.
  step anatomy-data bash "$top/assets/anatomy/build.sh"
  step tests env CANNULA_REQUIRE_ANATOMY=1 bash -c "cd '$top/build' && ctest --output-on-failure -j '$(nproc)' --timeout 600"
  step consumer bash "$top/scripts/consumer-test.sh"
fi
if [ "$sanitizers" -eq 1 ]; then step sanitizers bash "$top/scripts/sanitize.sh"; fi
# A test step is reproducible: the fuzz step runs its fixed campaign (fuzz.sh
# FUZZ_RUNS=fixed) unless FUZZ_RUNS is set otherwise.
if [ "$fuzz" -eq 1 ]; then step fuzz env FUZZ_RUNS="${FUZZ_RUNS-fixed}" bash "$top/scripts/fuzz.sh"; fi
if [ ${#failed[@]} -gt 0 ]; then
  echo "test.sh: failed: ${failed[*]}"
  exit 1
fi
