#!/usr/bin/env bash
# Configures and builds volscope into build/ (or build-sanitize/ with --sanitize). Installs what is missing first.
# Progress goes to stderr; the last line on stdout is the build directory.
# Usage: scripts/build.sh [--sanitize] [extra cmake -D options]
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
"$top/scripts/install-deps.sh" >&2
dir="$top/build"
args=()
for a in "$@"; do
  case "$a" in
    --sanitize) dir="$top/build-sanitize"; args+=(-DVOLSCOPE_SANITIZE=ON) ;;
    *) args+=("$a") ;;
  esac
done
cmake -S "$top" -B "$dir" -DVOLSCOPE_WERROR=ON "${args[@]}" >&2
cmake --build "$dir" -j"$(nproc)" >&2
echo "$dir"
