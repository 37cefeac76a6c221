#!/usr/bin/env bash
# The README's second command (and CI's): installs what is missing, builds, and
# runs the whole test suite with ctest.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$top/scripts/install-deps.sh"
bash "$top/scripts/build.sh"
cd "$top/build"
ctest --output-on-failure -j "$(nproc)" --timeout 600
