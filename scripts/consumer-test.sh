#!/usr/bin/env bash
# Installs cannula from ./build into a scratch prefix, configures and builds
# tests/consumer against it with find_package(cannula REQUIRED), and plans the
# bundled example with it (exit 0 only when the plan is a checked success).
#
#   bash scripts/consumer-test.sh [PREFIX]     (default: build/consumer-prefix)
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
prefix=${1:-$top/build/consumer-prefix}
work=$top/build/consumer-build
[ -f "$top/build/CMakeCache.txt" ] || { echo "consumer-test.sh: build first (scripts/build.sh)" >&2; exit 2; }
rm -rf "$prefix" "$work"
cmake --install "$top/build" --prefix "$prefix" >/dev/null
echo "consumer-test.sh: installed into $prefix:"
(cd "$prefix" && find . -maxdepth 4 \( -name 'cannula' -o -name '*.a' -o -name 'cannula*.cmake' \) -type f | sort | sed 's/^/  /')
echo "  $(find "$prefix/include/cannula" -name '*.h' | wc -l) headers"
# The consumer sees the installed prefix only, never the source or build tree.
cmake -S "$top/tests/consumer" -B "$work" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF | grep -E '^-- cannula'
cmake --build "$work" -j "$(nproc)" >/dev/null
"$work/plan_example" "$top/assets/example/example.json"
"$prefix/bin/cannula" --version
