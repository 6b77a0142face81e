#!/usr/bin/env bash
# Builds volscope and runs the whole test suite. Installs what it needs and fetches the CT head first.
# Usage: scripts/test.sh [--sanitize]   (--sanitize: AddressSanitizer + UndefinedBehaviorSanitizer build)
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
"$top/scripts/fetch-data.sh" >/dev/null
build=$("$top/scripts/build.sh" -DVOLSCOPE_BUILD_TESTS=ON "$@" | tail -n 1)
# intercept_tls_get_addr=0: GCC 12's LeakSanitizer misreads glibc 2.36's dynamic TLS of libraries loaded at run time
# (Mesa's), and at exit its tracer crashes on a bogus range ("DTLS 40 at 0x4776-0x1800005878", "Tracer caught signal
# 11"): 4 of 10 runs of the viewer test's `view --session` under Xvfb. Without the interception the leak check is
# the same otherwise (no new reports in the whole suite).
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:intercept_tls_get_addr=0
export LSAN_OPTIONS=suppressions=$top/tests/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir "$build" --output-on-failure -j"$(nproc)"
