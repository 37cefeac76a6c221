#!/usr/bin/env bash
# The README's first command: installs what is missing, builds, and plans the
# bundled example (assets/example/example.json), printing a summary and the plan.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$top/scripts/install-deps.sh"
bash "$top/scripts/build.sh" >/dev/null
cd "$top"
set +e
./build/cannula plan assets/example/example.json -o build/example-plan.json
code=$?
set -e
echo "plan (build/example-plan.json):"
cat build/example-plan.json
exit $code
