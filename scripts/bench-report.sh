#!/usr/bin/env bash
# docs/BENCHMARKS.md's "Current figures" in one command: runs the whole bench (the renderer sweeps with the peers, the
# scaling, pre-integration, lighting and distributed sections) into one folder and regenerates the section from the
# records (scripts/bench_report.py). The decision log below it is not touched.
#
# Usage: scripts/bench-report.sh [--reduced] [--from DIR] [--output DIR] [--build DIR] [--ct VOLUME]
#   (no option)   the full run: `volscope bench --peers --max-seconds 5` (every scene and view, 512x512),
#                 `--section scaling` (the default sizes), `--section preintegration`, `--section lighting` and
#                 `--section distributed` (when mpirun is there); over an hour on a 2-core machine: run it on a quiet
#                 one
#   --reduced     a complete but small run (every section, fewer variants, views and sizes): minutes
#   --from DIR    no run: regenerate from DIR's records (a run made by this script)
#   --output DIR  where the run goes (default bench_out/report)
#   --build DIR   the build folder holding src/volscope-bench (default build)
#   --ct VOLUME   the CT head (default: the bench's, data/Cranium.inv3 or Debian's; else /work/data/head.nrrd)
#   --check       with --from: fail if docs/BENCHMARKS.md is not what DIR's records make (the page is current)
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
failed="" reduced=0 from="" out="$top/bench_out/report" build="$top/build" ct="" check=0
while [ $# -gt 0 ]; do
  case "$1" in
    --reduced) reduced=1; shift ;;
    --from) from=$2; shift 2 ;;
    --output) out=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --ct) ct=$2; shift 2 ;;
    --check) check=1; shift ;;
    *) echo "bench-report: unknown option '$1' (see the header of $0)" >&2; exit 2 ;;
  esac
done
if [ -z "$from" ]; then
  bench="$build/src/volscope-bench"
  [ -x "$bench" ] || { echo "bench-report: $bench is not built (cmake --build $build --target volscope-bench)" >&2; exit 2; }
  if [ -z "$ct" ]; then
    for f in "$top/data/Cranium.inv3" /usr/share/doc/invesalius-examples/examples/Cranium.inv3 /work/data/head.nrrd; do
      [ -f "$f" ] && ct=$f && break
    done
  fi
  ctArgs=()
  [ -n "$ct" ] && ctArgs=(--ct "$ct")
  rm -rf "$out/sweeps" "$out/scaling" "$out/preintegration" "$out/lighting" "$out/distributed"
  mkdir -p "$out"
  if [ "$reduced" = 1 ]; then
    sweeps=(--quick --peers --scenes marschner-lobb,ct-bone,ct-u8-ramp)
    scaling=(--sizes 64x64x27,128x128x54 --size 128 --pixel-sizes 128,256 --pixel-volume 128x128x54)
    preintegration=(--frames 3)
    lighting=(--presets ct-bone --parts error --size 64 --frames 1 --light-buffers 64 --steps 1 --near-shadows 0)
    distributed=(--sizes 64 --ranks 1,2 --rounds 1)
  else
    sweeps=(--peers --max-seconds 5)
    scaling=()
    preintegration=()
    lighting=()
    distributed=()
  fi
  # A quality level that breaks its promise makes the sweeps exit 1 after writing every record: the page is still
  # regenerated (its table says which), and this script exits 1 at the end.
  if ! "$bench" "${sweeps[@]}" "${ctArgs[@]}" --no-plot --output "$out/sweeps" >"$out/sweeps.log" 2>&1; then
    [ -f "$out/sweeps/records.jsonl" ] ||
      { echo "bench-report: the sweeps failed: $(tail -1 "$out/sweeps.log")" >&2; exit 1; }
    failed="the sweeps exited non-zero: $(grep -m1 'broke its promise' "$out/sweeps.log" || tail -1 "$out/sweeps.log")"
  fi
  "$bench" --section scaling "${scaling[@]}" "${ctArgs[@]}" --no-plot --output "$out/scaling" >"$out/scaling.log" 2>&1 ||
    { echo "bench-report: the scaling section failed: $(tail -1 "$out/scaling.log")" >&2; exit 1; }
  "$bench" --section preintegration "${preintegration[@]}" --output "$out/preintegration" >"$out/preintegration.log" 2>&1 ||
    { echo "bench-report: the pre-integration section failed: $(tail -1 "$out/preintegration.log")" >&2; exit 1; }
  "$bench" --section lighting "${lighting[@]}" "${ctArgs[@]}" --output "$out/lighting" >"$out/lighting.log" 2>&1 ||
    { echo "bench-report: the lighting section failed: $(tail -1 "$out/lighting.log")" >&2; exit 1; }
  if command -v mpirun >/dev/null; then
    "$bench" --section distributed "${distributed[@]}" "${ctArgs[@]}" --output "$out/distributed" \
      >"$out/distributed.log" 2>&1 ||
      { echo "bench-report: the distributed section failed: $(tail -1 "$out/distributed.log")" >&2; exit 1; }
  fi
  from=$out
fi
records=()
for f in sweeps/records.jsonl scaling/scaling.jsonl preintegration/preintegration.jsonl lighting/lighting.jsonl \
  distributed/distributed.jsonl; do
  [ -f "$from/$f" ] && records+=("$from/$f")
done
[ ${#records[@]} -gt 0 ] || { echo "bench-report: no records in $from (sweeps/records.jsonl, ...)" >&2; exit 3; }
page="$top/docs/BENCHMARKS.md"
if [ "$check" = 1 ]; then
  copy=$(mktemp)
  trap 'rm -f "$copy"' EXIT
  cp "$page" "$copy"
  /usr/bin/python3 "$top/scripts/bench_report.py" "${records[@]}" --update "$copy"
  cmp -s "$page" "$copy" || { echo "bench-report: docs/BENCHMARKS.md is not what $from's records make" >&2; exit 1; }
  exit 0
fi
/usr/bin/python3 "$top/scripts/bench_report.py" "${records[@]}" --update "$page"
echo "bench-report: docs/BENCHMARKS.md's current figures regenerated from ${records[*]}" >&2
[ -z "$failed" ] || { echo "bench-report: $failed" >&2; exit 1; }
