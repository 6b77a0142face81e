#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz/) with clang, AddressSanitizer and UndefinedBehaviorSanitizer into
# build-fuzz/ and runs each for a bounded time from its seed corpus (tests/fuzz/corpus/<target>/, read-only: new
# inputs go to build-fuzz/corpus/<target>/). A crash stops the run with the input saved as
# build-fuzz/crash-<target>-*; copy it into tests/fuzz/corpus/<target>/crash-<what> so that CTest replays it, and fix.
# Usage: scripts/fuzz.sh [--seconds N] [--jobs N] [TARGET...]   (default: 30 s each, every target)
# Targets: nrrd metaimage nifti inv3 dicom preset session.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
seconds=30
jobs=1
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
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
limits=(-rss_limit_mb=2048 -malloc_limit_mb=512 -timeout=10)
[ "$jobs" -gt 1 ] && limits+=(-jobs="$jobs" -workers="$jobs")
# The targets write their input to a scratch folder under TMPDIR and remove it at exit; a crash leaves it here.
export TMPDIR="$dir/tmp"
mkdir -p "$TMPDIR"
for t in "${targets[@]}"; do
  mkdir -p "$dir/corpus/$t"
  echo "== fuzz_$t for ${seconds}s" >&2
  target_limits=()
  # GDCM allocates a data element's declared length before reading it (gdcm::ByteValue::SetLength): a 600-byte file
  # declaring 1.4 GB makes it allocate that much (tests/fuzz/known/dicom-gdcm-element-length-1.4gib; not yet
  # refused before GDCM reads). Until volscope checks element lengths against the file size, the DICOM target runs
  # with room for that allocation, so the run still finds everything else.
  [ "$t" = dicom ] && target_limits=(-rss_limit_mb=4096 -malloc_limit_mb=2048)
  (cd "$dir" && "$dir/tests/fuzz/fuzz_$t" "${limits[@]}" "${target_limits[@]}" -max_total_time="$seconds" -print_final_stats=1 \
    -artifact_prefix="$dir/crash-$t-" "$dir/corpus/$t" "$top/tests/fuzz/corpus/$t")
done
echo "fuzz.sh: every target ran ${seconds}s without a crash" >&2
