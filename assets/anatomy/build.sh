#!/usr/bin/env bash
# Builds the anatomy planning scenes (see README.md beside this file): installs
# the missing Debian packages (data, tetgen, octomap-tools, Python libraries),
# then writes the obstacle files into assets/anatomy/generated/ and the scene
# files into assets/anatomy/. Deterministic; about 30 s and 30 MB.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
bash "$here/../../scripts/install-deps.sh"
exec /usr/bin/python3 "$here/build_scenes.py" --out "$here/generated" --scenes "$here" "$@"
