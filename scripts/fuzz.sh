#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz/) with clang, AddressSanitizer and UndefinedBehaviorSanitizer into
# build-fuzz/ and runs each for a bounded time from its seed corpus (tests/fuzz/corpus/<target>/, read-only: new
# inputs go to build-fuzz/corpus/<target>/). A crash stops the run with the input saved as
# build-fuzz/crash-<target>-*; copy it into tests/fuzz/corpus/<target>/crash-<what> so that CTest replays it, and fix.
# Usage: scripts/fuzz.sh [--seconds N] [--runs N] [--seed N] [--jobs N] [TARGET...]
#   (default: 30 s each, every target, a random seed). CI runs a fixed seed and number of runs, so that its outcome
#   does not depend on luck or the machine's speed; --seconds still bounds each target.
# Targets: nrrd metaimage nifti inv3 dicom preset session.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
seconds=30
runs=-1
seed=0
jobs=1
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --runs) runs=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
[ ${#targets[@]} -gt 0 ] || targets=(nrrd metaimage nifti inv3 dicom preset session)

dir="$top/build-fuzz"
CC=clang CXX=clang++ cmake -S "$top" -B "$dir" -DVOLSCOPE_FUZZ=ON -DVOLSCOPE_BUILD_TESTS=OFF \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$dir" -j"$(nproc)" --target "${targets[@]/#/fuzz_}" >&2

export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export LSAN_OPTIONS=suppressions=$top/tests/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# 2 GiB of RSS and 512 MiB in one allocation: a reader must refuse an absurd header before it allocates, so a
# tiny input never gets near either.
limits=(-rss_limit_mb=2048 -malloc_limit_mb=512 -timeout=10 -runs="$runs" -seed="$seed")
[ "$jobs" -gt 1 ] && limits+=(-jobs="$jobs" -workers="$jobs")
# The targets write their input to a scratch folder under TMPDIR and remove it at exit; a crash leaves it here.
export TMPDIR="$dir/tmp"
mkdir -p "$TMPDIR"
for t in "${targets[@]}"; do
  mkdir -p "$dir/corpus/$t"
  echo "== fuzz_$t for ${seconds}s$([ "$runs" -ge 0 ] && echo " or $runs runs")" >&2
  (cd "$dir" && "$dir/tests/fuzz/fuzz_$t" "${limits[@]}" -max_total_time="$seconds" -print_final_stats=1 \
    -artifact_prefix="$dir/crash-$t-" "$dir/corpus/$t" "$top/tests/fuzz/corpus/$t")
done
echo "fuzz.sh: every target ran without a crash" >&2
