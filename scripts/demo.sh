#!/usr/bin/env bash
# The README's first command: installs what is missing, builds, and plans the
# bundled example (assets/example/example.json), printing a summary and the plan,
# and draws it to build/example-plan.svg and as a 3D page to build/example-plan.html.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$top/scripts/install-deps.sh"
bash "$top/scripts/build.sh" >/dev/null
cd "$top"
set +e
./build/cannula plan assets/example/example.json -o build/example-plan.json \
  --figure build/example-plan.svg --view build/example-plan.html
code=$?
set -e
echo "plan (build/example-plan.json):"
cat build/example-plan.json
echo "figure (four views of the plan; open it in a browser): $top/build/example-plan.svg"
echo "3D view (orbit, zoom, pan; open it in a browser, works offline): $top/build/example-plan.html"
exit $code
