#!/usr/bin/env bash
# docs/BENCHMARKS.md's generator and its references (scripts/bench_report.py, scripts/check-benchmarks-refs.py):
# a tiny fixture of the bench harness's records becomes the expected Markdown, the same twice; --update replaces the
# "Current figures" section only; each kind of malformed record is refused with one line naming the file and line
# (exit 3); the source tree's references to BENCHMARKS.md sections hold, and a missing section is caught.
# Usage: bench_report_test.sh SOURCE_DIR
# (check-benchmarks-refs: skip: the references below are the test's own fixtures.)
set -u
src=$(readlink -f "${1:-.}")
fixtures="$src/tests/fixtures/bench_report"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failed=0
fail() { echo "FAIL: $*"; failed=$((failed + 1)); }
report=("/usr/bin/python3" "$src/scripts/bench_report.py")

# The fixture gives the expected page, byte for byte, and the same on a second run.
"${report[@]}" "$fixtures/records.jsonl" >"$work/out.md" 2>"$work/err" || fail "the fixture was refused: $(cat "$work/err")"
diff -u "$fixtures/expected.md" "$work/out.md" >"$work/diff" || fail "the fixture's Markdown differs: $(head -20 "$work/diff")"
"${report[@]}" "$fixtures/records.jsonl" >"$work/again.md" 2>/dev/null
cmp -s "$work/out.md" "$work/again.md" || fail "two runs on the same records differ"

# --update replaces the current figures and keeps what is around them.
printf '# Benchmarks\n\nintro\n\n## Current figures (generated)\n\nold figures\n\n## Decision log\n\n- kept\n' >"$work/page.md"
"${report[@]}" "$fixtures/records.jsonl" --update "$work/page.md" || fail "--update failed"
grep -q "old figures" "$work/page.md" && fail "--update left the old figures"
grep -q "^intro$" "$work/page.md" || fail "--update lost the text before the section"
tail -n 3 "$work/page.md" | grep -q "^- kept$" || fail "--update lost the decision log"
grep -q "ct-u8-ramp: time and error per renderer" "$work/page.md" || fail "--update did not write the figures"
printf '# Benchmarks\n\nno section\n' >"$work/nosection.md"
"${report[@]}" "$fixtures/records.jsonl" --update "$work/nosection.md" 2>/dev/null && fail "--update on a page without the section succeeded"

# Malformed records: each refused with exit 3 and one line naming the file and the line.
first=$(head -n 1 "$fixtures/records.jsonl")
broken() {  # NAME PYTHON_EXPRESSION_ON_r
  /usr/bin/python3 -c "import json,sys; r=json.loads(sys.argv[1]); $2; print(json.dumps(r))" "$first" >"$work/$1.jsonl"
}
broken schema 'r["schema"]="volscope-bench/0"'
broken missing 'del r["median_ms"]'
broken type 'r["frames"]="three"'
broken negative 'r["median_ms"]=-1.0'
broken section 'r["section"]="nonsense"'
broken rmse 'r["rmse"]="high"'
echo '{"schema": "volscope-bench/1", "program": ' >"$work/json.jsonl"
: >"$work/empty.jsonl"
for name in schema missing type negative section rmse json empty; do
  "${report[@]}" "$work/$name.jsonl" >/dev/null 2>"$work/err"
  rc=$?
  [ "$rc" -eq 3 ] || fail "$name: exit $rc, not 3"
  [ "$(wc -l <"$work/err")" -eq 1 ] || fail "$name: not one line: $(cat "$work/err")"
  grep -q "$name.jsonl" "$work/err" || fail "$name: the message does not name the file: $(cat "$work/err")"
done
"${report[@]}" >/dev/null 2>&1
[ $? -eq 2 ] || fail "no arguments: not a usage error (2)"

# The references to BENCHMARKS.md's sections from src/, bench/, scripts/, tests/ hold...
/usr/bin/python3 "$src/scripts/check-benchmarks-refs.py" "$src" >"$work/refs" || fail "broken references: $(cat "$work/refs")"
# ... and a missing one is caught (a tree whose page lacks the section a comment names).
mkdir -p "$work/tree/docs" "$work/tree/src"
printf '# Benchmarks\n\n## Slicing\n\n- kSomething: 2x\n' >"$work/tree/docs/BENCHMARKS.md"
printf '// ok (docs/BENCHMARKS.md, "Slicing": kSomething)\n// wrapped (docs/BENCHMARKS.md, "Shear-warp\n// tuning decisions": kGone)\n' >"$work/tree/src/a.h"
/usr/bin/python3 "$src/scripts/check-benchmarks-refs.py" "$work/tree" >"$work/refs" && fail "a missing section passed"
grep -q 'has no section "Shear-warp tuning decisions"' "$work/refs" || fail "the missing section is not named: $(cat "$work/refs")"
grep -q '"Slicing"' "$work/refs" && fail "a section that exists was reported: $(cat "$work/refs")"
printf '// (docs/BENCHMARKS.md, "Slicing": kOther)\n' >"$work/tree/src/a.h"
/usr/bin/python3 "$src/scripts/check-benchmarks-refs.py" "$work/tree" >"$work/refs" && fail "an entry the section lacks passed"

[ "$failed" -eq 0 ] && echo "bench_report_test: all passed"
exit $((failed > 0))
