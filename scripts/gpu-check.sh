#!/usr/bin/env bash
# The GPU check of issue 26 (point 8): builds volscope from this tree (no network: nothing is installed or fetched)
# and runs the GL part of the scaling benchmark (docs/BENCHMARKS.md, "Scaling"): raymarch and slice at 512^3 and
# 1024x1024x432, 1024x1024 images, through the EGL device platform (no display). Writes OUT/gpu-check.csv (the
# benchmark's columns plus the card and the GL context), OUT/gpu-info.txt (nvidia-smi's card, GL_RENDERER and
# GL_VERSION) and OUT/scaling.md. The whole check stops at --minutes (default 8), build included.
#
# Usage: scripts/gpu-check.sh [--out DIR] [--ct VOLUME] [--sizes LIST] [--size N] [--build DIR] [--minutes M]
#   --out DIR      where the results go (default build-gpu/gpu-check; on the device tool: --out "$OUT")
#   --ct VOLUME    the CT head (default data/Cranium.inv3, then data/head.nrrd: copy it there first, the device
#                  cannot fetch it)
#   --sizes LIST   volume sizes (default 512x512x512,1024x1024x432); --size N the image (default 1024)
#   --build DIR    the build folder (default build-gpu, configured Release without tests)
# Off a GPU (llvmpipe here) it runs all the same, says so, and is tested that way with small sizes:
#   scripts/gpu-check.sh --build build --sizes 48x48x24,64x64x32 --size 96
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
start=$(date +%s)
out="$top/build-gpu/gpu-check"
ct=""
sizes=512x512x512,1024x1024x432
size=1024
build="$top/build-gpu"
minutes=8
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --ct) ct=$2; shift 2 ;;
    --sizes) sizes=$2; shift 2 ;;
    --size) size=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --minutes) minutes=$2; shift 2 ;;
    *) echo "gpu-check: unknown option '$1' (see the header of $0)" >&2; exit 2 ;;
  esac
done
die() { echo "gpu-check: $*" >&2; exit "${code:-1}"; }
left() { echo $((minutes * 60 - ($(date +%s) - start))); }
mkdir -p "$out"
out=$(cd "$out" && pwd)

# The CT head first: without it nothing else is worth the time.
if [ -z "$ct" ]; then
  for f in "$top/data/Cranium.inv3" "$top/data/head.nrrd" /usr/share/doc/invesalius-examples/examples/Cranium.inv3; do
    [ -f "$f" ] && ct=$f && break
  done
fi
[ -n "$ct" ] && [ -f "$ct" ] || code=3 die "no CT head: copy it to $top/data/Cranium.inv3 (scripts/fetch-data.sh) or give --ct VOLUME; this machine cannot fetch it"

# The card, where there is one.
card="none (no nvidia-smi)"
if command -v nvidia-smi >/dev/null 2>&1; then
  card=$(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>/dev/null | head -1) ||
    card="none (nvidia-smi failed)"
  [ -n "$card" ] || card="none (nvidia-smi lists no GPU)"
fi

# Build tools and libraries: one line naming what is missing (nothing can be installed here).
for tool in cmake c++ make; do
  command -v "$tool" >/dev/null 2>&1 || code=1 die "missing build tool: $tool (Debian: scripts/install-deps.sh; this machine has no network)"
done
if command -v dpkg-query >/dev/null 2>&1; then
  # What the program and volscope-bench link (scripts/install-deps.sh has the whole list with the reasons).
  need=(libglm-dev libcli11-dev nlohmann-json3-dev libpugixml-dev libarchive-dev zlib1g-dev libopenimageio-dev
        libopencv-core-dev openimageio-tools libbenchmark-dev libegl-dev libglfw3-dev libgdcm-dev libgdcm-tools
        libimgui-dev libfftw3-dev libtbb-dev)
  missing=()
  for p in "${need[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] || code=1 die "missing build dependencies: ${missing[*]} (Debian: scripts/install-deps.sh; this machine has no network)"
fi
log="$out/build.log"
if [ ! -f "$build/CMakeCache.txt" ]; then
  if ! cmake -S "$top" -B "$build" -DCMAKE_BUILD_TYPE=Release -DVOLSCOPE_BUILD_TESTS=OFF >"$log" 2>&1; then
    what=$(grep -o 'Could not find a package configuration file provided by "[^"]*"\|Could NOT find [A-Za-z0-9_]*' "$log" | head -1)
    code=1 die "cmake could not configure: ${what:-see $log} (a missing build dependency; this machine has no network)"
  fi
fi
echo "gpu-check: building volscope-bench in $build ($(nproc) cores)" >&2
cmake --build "$build" -j"$(nproc)" --target volscope-bench >>"$log" 2>&1 ||
  code=1 die "the build failed: $(grep -m1 -i 'error' "$log" || echo "see $log")"
bench="$build/src/volscope-bench"
echo "gpu-check: built in $(($(date +%s) - start)) s" >&2

# The benchmark, within what is left of the time (a minute kept for the outputs).
remaining=$(($(left) - 30))
[ "$remaining" -gt 60 ] || code=1 die "the build took the time: $(left) s left of $minutes min"
set +e
timeout "$remaining" "$bench" --scaling --gl egl --renderers raymarch,slice --sizes "$sizes" --size "$size" \
  --pixel-sizes none --no-peers --no-plot --ct "$ct" --cache "$out/cache" --output "$out" \
  --budget $((remaining / 2)) --max-minutes $(((remaining + 59) / 60)) --max-rss 98304 >"$out/bench.log" 2>&1
rc=$?
set -e
rm -rf "$out/cache"  # the resampled volumes: large, and made again in seconds
[ -f "$out/scaling.csv" ] || code=1 die "the benchmark wrote no CSV (exit $rc): $(tail -1 "$out/bench.log")"

# One CSV: the benchmark's columns after the card and the GL context (no python on the device for sure: awk).
gl=$(grep -o 'egl ([^)]*): [^|"]*' "$out/scaling.csv" | head -1 || true)
awk -v card="${card//\"/}" -v gl="${gl//\"/}" 'NR == 1 { print "card,gl," $0; next } { printf "\"%s\",\"%s\",%s\n", card, gl, $0 }' \
  "$out/scaling.csv" >"$out/gpu-check.csv"
{
  echo "card: $card"
  echo "gl: ${gl:-no GL context was made (see $out/cells/*.log)}"
  echo "command: scripts/gpu-check.sh --sizes $sizes --size $size (benchmark exit $rc, $(($(date +%s) - start)) s in all)"
} >"$out/gpu-info.txt"
cat "$out/gpu-info.txt"
cat "$out/scaling.md"
case "$gl" in
  *NVIDIA*) ;;
  *) echo "gpu-check: note: the GL context is not an NVIDIA one (${gl:-none}): these are not GPU figures" >&2 ;;
esac
[ "$rc" -eq 0 ] || code=1 die "the benchmark exited $rc (124: out of time): $(tail -1 "$out/bench.log")"
echo "gpu-check: wrote $out/gpu-check.csv" >&2
