#!/bin/bash
# Rewrites the stored outcomes of the sphere regression suite after a
# deliberate change in planner behaviour:
#   scripts/update-regression.sh [BUILD_DIR]      (default: build)
# then review `git diff tests/regression/expected.jsonl` and commit it.
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
"$build/cannula" batch --manifest tests/regression/manifest.txt \
  -o tests/regression/expected.jsonl --threads 2 --quiet
echo "updated tests/regression/expected.jsonl ($(wc -l < tests/regression/expected.jsonl) rows);" \
     "review with: git diff --stat tests/regression/expected.jsonl"
