#!/usr/bin/env bash
# Issue 4's peer comparison in one run: volscope's ray-marcher (every skip configuration, against the reference) and
# VTK 9.1's vtkGPUVolumeRayCastMapper on the same scene, one after the other on the same machine.
# Usage: bench/run_peer.sh BUILD_DIR [extra volscope_gl_bench options, e.g. --tf ct-skin]
# Needs python3-vtk9 and xvfb (Debian: apt-get install python3-vtk9 xvfb).
set -euo pipefail
build=${1:?usage: bench/run_peer.sh BUILD_DIR [options]}
shift
here=$(cd "$(dirname "$0")" && pwd)
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$build/src/render/gl/volscope_gl_bench" --export "$dir" --frames 5 "$@"
xvfb-run -a -s "-screen 0 1280x1024x24" /usr/bin/python3 "$here/vtk_peer.py" "$dir" 5
