#!/usr/bin/env bash
# Installs cannula from ./build into a scratch prefix, configures and builds
# tests/consumer against it with find_package(cannula REQUIRED), and plans the
# bundled example with it (exit 0 only when the plan is a checked success).
# When the build has the Python module, the installed package plans the
# example too, imported from the prefix alone.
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
if grep -q '^CANNULA_BUILD_PYTHON:BOOL=ON' "$top/build/CMakeCache.txt"; then
  python=$(sed -n 's/^Python_EXECUTABLE:[A-Z]*=//p' "$top/build/CMakeCache.txt")
  [ -n "$python" ] || { echo "consumer-test.sh: no Python_EXECUTABLE in build/CMakeCache.txt" >&2; exit 1; }
  site=$(find "$prefix/lib" -path '*/cannula/__init__.py' | head -1)
  [ -n "$site" ] || { echo "consumer-test.sh: the Python package was not installed" >&2; exit 1; }
  site=$(dirname "$(dirname "$site")")
  echo "consumer-test.sh: the Python package in ${site#"$prefix"/}:"
  (cd / && PYTHONPATH="$site" "$python" -c '
import sys, cannula
assert cannula.__file__.startswith(sys.argv[2]), cannula.__file__
plan, backbone = cannula.plan(sys.argv[1])
assert plan["status"] == "success" and backbone.shape[1] == 3, plan
print("  cannula.plan: %s, tip error %.4f, %d backbone points" % (plan["status"], plan["tip_error"], len(backbone)))
' "$top/assets/example/example.json" "$site")
fi
