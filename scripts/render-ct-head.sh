#!/usr/bin/env bash
# The main job: render Debian's CT head (invesalius-examples, Cranium.inv3) with the ct-bone preset, offscreen,
# to out/ct-head-bone.png. Installs what it needs, fetches the data and builds first; each step is idempotent.
# Extra arguments go to `volscope render` (e.g. --preset ct-skin --azimuth 30).
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
build=$("$top/scripts/build.sh" -DVOLSCOPE_BUILD_TESTS=OFF | tail -n 1)
ct=$("$top/scripts/fetch-data.sh")
mkdir -p "$top/out"
"$build/src/volscope" render "$ct" --preset ct-bone --size 512x512 --output "$top/out/ct-head-bone.png" --stats "$@"
echo "wrote $top/out/ct-head-bone.png"
