#!/usr/bin/env bash
# Times two builds of shearwarp_profile against each other on a shared, noisy machine.
#
# Usage: scripts/shearwarp-ab.sh ROUNDS OLD_BINARY NEW_BINARY PROFILE_ARGUMENTS...
#   e.g. scripts/shearwarp-ab.sh 12 /tmp/old/shearwarp_profile build/bench/shearwarp_profile \
#          levels.raw 256 256 108 0.957 0.957 1.5 15.73 -1024 --direction 1,0,0,0,-1,0,0,0,1 \
#          --rgba8 --threads 1 --frames 15 --azimuth 30 --elevation 20
#   (the volume's arguments are what `shearwarp_bench --dump-levels FILE` prints)
#
# Runs the two in turn, ROUNDS times each, each run writing its medians as the bench harness's records
# (shearwarp_profile --records), and prints, per stage (frame, composite, warp), the minimum and the 25th percentile of
# each build's per-run medians and their ratios old / new (above 1: the new build is faster). A shared VM can switch
# between two speeds for minutes at a time, so a median over runs mixes the two; the minimum and the lower quartile
# compare runs of the fast speed. Use two builds, not one build with a switch (docs/BENCHMARKS.md, "Shear-warp
# against VolPack": what two builds say). The records of every run stay in $AB_RECORDS when it is set.
set -euo pipefail
if [ $# -lt 4 ]; then
    sed -n '4,8p' "$0" >&2
    exit 2
fi
rounds=$1 old=$2 new=$3
shift 3
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
for round in $(seq "$rounds"); do
    for side in old new; do
        binary=$old
        [ "$side" = new ] && binary=$new
        f="$dir/$side-$round.jsonl"
        # A build from before the harness has no --records: its "median ms: STAGE MS ..." line makes the records.
        if ! "$binary" "$@" --records "$f" >/dev/null 2>&1; then
            rm -f "$f"
            "$binary" "$@" | grep '^median ms' | tail -n 1 | python3 -c '
import json, sys
words = sys.stdin.read().split()[2:]
for stage, ms in zip(words[0::2], words[1::2]):
    print(json.dumps({"notes": {"stage": stage}, "median_ms": float(ms)}))' >"$f"
        fi
    done
done
[ -n "${AB_RECORDS:-}" ] && cat "$dir"/*.jsonl >"$AB_RECORDS"
python3 - "$dir" "$rounds" <<'PY'
import json, os, sys
folder, rounds = sys.argv[1], int(sys.argv[2])
def medians(side, stage):
    out = []
    for n in range(1, rounds + 1):
        for line in open(os.path.join(folder, "%s-%d.jsonl" % (side, n))):
            r = json.loads(line)
            if r["notes"].get("stage") == stage:
                out.append(r["median_ms"])
    return out
def quartile(values):
    values = sorted(values)
    return values[(len(values) - 1) // 4]
for stage in ("frame", "composite", "warp"):
    a, b = medians("old", stage), medians("new", stage)
    if not a or not b:
        continue
    print("%-9s old min %6.2f p25 %6.2f ms | new min %6.2f p25 %6.2f ms | old / new: min %.3f, p25 %.3f"
          % (stage, min(a), quartile(a), min(b), quartile(b), min(a) / min(b), quartile(a) / quartile(b)))
PY
