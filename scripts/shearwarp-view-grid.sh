#!/usr/bin/env bash
# Shear-warp against VolPack over a grid of views of the CT head: runs shearwarp_bench once per view (elevations 0,
# 20, 40 by azimuths 0 to 90 in steps of 15) and prints one line a view: VolPack grey's median frame, volscope's ratios
# (VolPack grey / volscope into the 8-bit target, one thread and two, within rounds) and both RMSE against the
# reference. Run it with nothing else on the machine; each view takes 15-30 s.
#   scripts/shearwarp-view-grid.sh [BUILD_DIR] [extra shearwarp_bench arguments]
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$top/build}
shift || true
bench=$build/src/render/shearwarp/shearwarp_bench
[[ -x $bench ]] || { echo "shearwarp-view-grid.sh: $bench is not built (configure with VOLPACK found)" >&2; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
ratio() { sed -n "s/^  ratio volpack grey \/ shearwarp $1, 8-bit (within rounds): median \([0-9.]*\)x.*/\1/p"; }
printf '%-9s %-9s %-16s %-12s %-12s %-10s %s\n' azimuth elevation "volpack grey ms" "1 thread" "2 threads" "rmse" "volpack rmse"
for elevation in 0 20 40; do
    for azimuth in 0 15 30 45 60 75 90; do
        log=$("$bench" --frames 5 --reps 16 --out "$out" --azimuth "$azimuth" --elevation "$elevation" "$@" 2>&1)
        printf '%-9s %-9s %-16s %-12s %-12s %-10s %s\n' "$azimuth" "$elevation" \
            "$(sed -n 's/^  volpack grey  *median *\([0-9.]*\) ms.*/\1/p' <<<"$log")" \
            "$(ratio "1 thread" <<<"$log")x" "$(ratio "2 threads" <<<"$log")x" \
            "$(sed -n 's/^shearwarp vs reference: RMSE \([0-9.]*\).*/\1/p' <<<"$log" | head -n 1)" \
            "$(sed -n 's/^volpack grey:.*RMSE \([0-9.]*\).*/\1/p' <<<"$log")"
    done
done
