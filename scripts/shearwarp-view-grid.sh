#!/usr/bin/env bash
# Shear-warp against VolPack over a grid of views of the CT head: runs shearwarp_bench once per view (elevations 0,
# 20, 40 by azimuths 0 to 90 in steps of 15) and prints one line a view from its records (the bench harness's:
# OUTPUT/records.jsonl): VolPack grey's median frame, VolPack grey / volscope into the 8-bit target, one thread and two,
# within rounds, and both RMSE against the reference. Run it with nothing else on the machine; each view takes 15-30 s.
#   scripts/shearwarp-view-grid.sh [BUILD_DIR] [extra shearwarp_bench arguments]
# With GRID_RECORDS=FILE every view's records are kept in FILE.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$top/build}
shift || true
bench=$build/bench/shearwarp_bench
[[ -x $bench ]] || { echo "shearwarp-view-grid.sh: $bench is not built (cmake --build $build --target shearwarp_bench)" >&2; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
printf '%-9s %-9s %-16s %-12s %-12s %-10s %s\n' azimuth elevation "volpack grey ms" "1 thread" "2 threads" "rmse" "volpack rmse"
for elevation in 0 20 40; do
    for azimuth in 0 15 30 45 60 75 90; do
        "$bench" --frames 5 --reps 16 --output "$out" --azimuth "$azimuth" --elevation "$elevation" "$@" >/dev/null 2>&1
        [ -n "${GRID_RECORDS:-}" ] && cat "$out/records.jsonl" >>"$GRID_RECORDS"
        python3 - "$out/records.jsonl" "$azimuth" "$elevation" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
def row(section, variant, peer=None):
    for r in rows:
        if r["section"] == section and r["variant"] == variant and (peer is None or r["notes"].get("peer") == peer):
            return r
    return None
grey, one = row("shearwarp-rounds", "volpack grey"), row("shearwarp-rounds", "shearwarp 1 thread")
def ratio(variant):
    r = row("ratio", variant, "volpack grey")
    return "%.2fx" % (1.0 / r["figures"]["paired_ratio"]) if r else "-"
print("%-9s %-9s %-16s %-12s %-12s %-10s %s" % (sys.argv[2], sys.argv[3], "%.2f" % grey["median_ms"] if grey else "-",
      ratio("shearwarp 1 thread, 8-bit"), ratio("shearwarp 2 threads, 8-bit"),
      "%.5f" % one["rmse"] if one else "-", "%.5f" % grey["rmse"] if grey and "rmse" in grey else "-"))
PY
    done
done
