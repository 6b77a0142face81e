# Sourced by the shell tests after they have resolved their arguments' paths: a scratch folder to work in (removed
# at exit), pass/fail counters, and `finish [NAME]`, the closing "N passed, M failed" line and the exit status.
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work" || exit 1
passed=0
failed=0
pass() { passed=$((passed + 1)); }
fail() { echo "FAIL: $*"; failed=$((failed + 1)); }
finish() {
  echo "${1:+$1: }$passed passed, $failed failed"
  [ "$failed" -eq 0 ]
}
