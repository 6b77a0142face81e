#!/usr/bin/env bash
# Times two builds of shearwarp_profile against each other on a shared, noisy machine.
#
# Usage: scripts/shearwarp-ab.sh ROUNDS OLD_BINARY NEW_BINARY PROFILE_ARGUMENTS...
#   e.g. scripts/shearwarp-ab.sh 12 /tmp/old/shearwarp_profile build/src/render/shearwarp/shearwarp_profile \
#          levels.raw 256 256 108 0.957 0.957 1.5 15.73 -1024 --direction 1,0,0,0,-1,0,0,0,1 \
#          --rgba8 --threads 1 --frames 15 --azimuth 30 --elevation 20
#   (the volume's arguments are what `shearwarp_bench --dump-levels FILE` prints)
#
# Runs the two in turn, ROUNDS times each, and prints, per stage (frame, composite, warp), the minimum and the 25th
# percentile of each build's per-run medians and their ratios old / new (above 1: the new build is faster). A shared VM
# can switch between two speeds for minutes at a time (a frame of the CT head at azimuth 30, elevation 20 took about
# 10.5 ms in one and 17 ms in the other on the Intel VM of the earlier sessions, 4.0 and 5.8 ms on an AMD one), so a
# median over runs mixes the two; the minimum and the lower quartile compare runs of the fast speed. Use two builds, not
# one build with a switch: a switch's branch and the code both sides keep skew small differences (docs/BENCHMARKS.md,
# "what two builds say").
set -euo pipefail
if [ $# -lt 4 ]; then
    sed -n '4,8p' "$0" >&2
    exit 2
fi
rounds=$1 old=$2 new=$3
shift 3
for _ in $(seq "$rounds"); do
    for binary in "$old" "$new"; do
        line=$("$binary" "$@" | grep '^median ms' | tail -n 1)
        echo "$binary $line"
    done
done | python3 -c '
import sys
runs = {}
for line in sys.stdin:
    words = line.split()
    stages = dict(zip(words[3::2], map(float, words[4::2])))
    runs.setdefault(words[0], []).append(stages)
old, new = sys.argv[1], sys.argv[2]
def quartile(values):
    values = sorted(values)
    return values[(len(values) - 1) // 4]
for stage in ("frame", "composite", "warp"):
    a = [r[stage] for r in runs[old]]
    b = [r[stage] for r in runs[new]]
    print("%-9s old min %6.2f p25 %6.2f ms | new min %6.2f p25 %6.2f ms | old / new: min %.3f, p25 %.3f"
          % (stage, min(a), quartile(a), min(b), quartile(b), min(a) / min(b), quartile(a) / quartile(b)))
' "$old" "$new"
