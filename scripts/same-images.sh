#!/usr/bin/env bash
# Renders one fixed matrix of images (every renderer, both projections, each mode a renderer has and each of its
# knobs) with two volscope executables and compares them with `idiff -fail 0`: a refactoring that claims "no change
# in what any image looks like" must pass it, bit for bit.
# Usage: scripts/same-images.sh OLD_VOLSCOPE NEW_VOLSCOPE [WORKDIR]
#        scripts/same-images.sh --render VOLSCOPE DIR     (only render the matrix into DIR)
# OLD_VOLSCOPE may also be a folder that --render filled before (a baseline kept from an earlier build).
# The volumes: the CT head (scripts/fetch-data.sh) and a generated ball. At 128x128 the whole matrix takes a few
# minutes on two cores, most of it the reference.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)

# name | renderer | options (the volume is chosen by the name's prefix: head- or ball-)
matrix() {
  cat <<'EOF'
head-ref-bone|reference|--preset ct-bone
head-ref-skin-az30|reference|--preset ct-skin --azimuth 30 --elevation 20
head-ref-persp|reference|--preset ct-bone --projection perspective --azimuth -40
head-ref-mip|reference|--mode mip --azimuth 60
head-ref-early|reference|--preset ct-skin --early-termination
head-rm-bone|raymarch|--preset ct-bone
head-rm-skin-az30|raymarch|--preset ct-skin --azimuth 30 --elevation 20
head-rm-persp|raymarch|--preset ct-bone --projection perspective --azimuth -40
head-rm-mip|raymarch|--mode mip --azimuth 60
head-rm-minip|raymarch|--mode minip
head-rm-average|raymarch|--mode average --elevation 30
head-rm-preint|raymarch|--preset ct-skin --preintegration --step 0.5
head-rm-jitter|raymarch|--jitter --seed 7
head-rm-noskip|raymarch|--no-empty-space-skipping --early-termination --zoom 1.5
head-sl-bone|slice|--preset ct-bone
head-sl-skin-az30|slice|--preset ct-skin --azimuth 30 --elevation 20
head-sl-persp|slice|--preset ct-bone --projection perspective --azimuth -40
head-sl-btf|slice|--back-to-front --step 0.5
head-sl-preint|slice|--preintegration --step 0.5 --preset ct-skin
head-sl-early|slice|--early-termination --elevation -30
head-sl-noskip|slice|--no-empty-space-skipping --roll 20
head-sw-bone|shearwarp|--preset ct-bone
head-sw-skin-az30|shearwarp|--preset ct-skin --azimuth 30 --elevation 20
head-sw-az75|shearwarp|--preset ct-bone --azimuth 75 --elevation 20
head-sw-az45el40|shearwarp|--preset ct-skin --azimuth 45 --elevation 40
head-sw-persp|shearwarp|--preset ct-bone --projection perspective --azimuth -40
head-sw-mip|shearwarp|--mode mip --azimuth 60
head-sw-minip|shearwarp|--mode minip --elevation 10
head-sw-average|shearwarp|--mode average
head-sw-threshold|shearwarp|--opacity-threshold 0.05 --early-termination
head-sw-zoom|shearwarp|--zoom 2.5 --roll 15 --background 0.2,0.3,0.4
head-sp-bone|splat|--preset ct-bone
head-sp-persp|splat|--preset ct-skin --projection perspective --azimuth 30
head-sp-kernel|splat|--splat-radius 2 --splat-sigma 0.7 --splat-sheet 2
head-fo-average|fourier|--mode average --azimuth 20
head-fo-linear|fourier|--mode average --fourier-filter linear --fourier-padding 1.5
ball-ref|reference|--preset ct-bone --azimuth 10
ball-rm|raymarch|--azimuth 10
ball-sl|slice|--azimuth 10
ball-sw|shearwarp|--azimuth 10 --elevation 35
ball-sp|splat|--azimuth 10
EOF
}

render_matrix() {
  local exe=$1 dir=$2 head ball
  mkdir -p "$dir"
  head=$("$top/scripts/fetch-data.sh")
  ball="$dir/ball.nrrd"
  [ -f "$ball" ] || "$exe" generate ball "$ball" --size 48
  matrix | while IFS='|' read -r name renderer args; do
    local volume=$head
    case "$name" in ball-*) volume=$ball ;; esac
    # shellcheck disable=SC2086
    "$exe" render "$volume" --renderer "$renderer" --size 128x128 $args --output "$dir/$name.exr" </dev/null ||
      { echo "same-images: $exe failed on $name" >&2; exit 1; }
  done
}

if [ "${1:-}" = "--render" ]; then
  [ $# -eq 3 ] || { echo "usage: $0 --render VOLSCOPE DIR" >&2; exit 2; }
  render_matrix "$2" "$3"
  exit 0
fi
[ $# -ge 2 ] || { echo "usage: $0 OLD_VOLSCOPE|BASELINE_DIR NEW_VOLSCOPE [WORKDIR]" >&2; exit 2; }
work=${3:-$(mktemp -d)}
if [ -d "$1" ]; then old=$1; else old="$work/old"; render_matrix "$1" "$old"; fi
render_matrix "$2" "$work/new"
differ=0
count=0
for image in "$old"/*.exr; do
  name=$(basename "$image")
  count=$((count + 1))
  if ! idiff -q -fail 0 -warn 0 "$image" "$work/new/$name" >/dev/null 2>&1; then
    echo "same-images: $name differs"
    idiff -fail 0 -warn 0 "$image" "$work/new/$name" | grep -iE "mean error|max error" || true
    differ=$((differ + 1))
  fi
done
echo "same-images: $((count - differ)) of $count images identical bit for bit ($work)"
[ "$differ" -eq 0 ]
