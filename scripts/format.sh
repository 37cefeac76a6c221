#!/usr/bin/env bash
# Formats every tracked C++ source (*.cpp, *.h) with the repository's
# .clang-format, using clang-format-14 (Debian 12's; another version may
# format differently).
#
#   bash scripts/format.sh           # rewrite the files in place
#   bash scripts/format.sh --check   # list the files that differ; exit 1 if any (CI)
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cf=${CLANG_FORMAT:-clang-format-14}
command -v "$cf" >/dev/null || { echo "format.sh: $cf not found (apt-get install clang-format-14)" >&2; exit 2; }
check=0
case ${1:-} in
  --check) check=1 ;;
  "") ;;
  *) echo "usage: $0 [--check]" >&2; exit 2 ;;
esac
cd "$top"
mapfile -t files < <(git ls-files '*.cpp' '*.h')
if [ "$check" -eq 0 ]; then
  "$cf" -i --style=file "${files[@]}"
  echo "format.sh: formatted ${#files[@]} files"
  exit 0
fi
differ=()
for f in "${files[@]}"; do
  "$cf" --style=file "$f" | cmp -s - "$f" || differ+=("$f")
done
if [ ${#differ[@]} -gt 0 ]; then
  echo "format.sh: ${#differ[@]} of ${#files[@]} files differ from .clang-format ($cf):"
  printf '  %s\n' "${differ[@]}"
  echo "format.sh: run 'bash scripts/format.sh' to fix them"
  exit 1
fi
echo "format.sh: all ${#files[@]} files match .clang-format"
