#!/usr/bin/env bash
# The volscope command line end to end: real runs of the binary, bad input of every kind (one-line error naming the
# file, the documented exit code, no output file left behind), round trips through convert and sessions.
# Usage: cli_test.sh VOLSCOPE_BINARY SOURCE_DIR
set -u
volscope=$1
source_dir=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
passed=0
failed=0

pass() { passed=$((passed + 1)); }
fail() { echo "FAIL: $*"; failed=$((failed + 1)); }

# expect_error CODE TEXT OUTPUT -- ARGS: runs volscope ARGS, wants exit CODE, one stderr line containing TEXT,
# and no file at OUTPUT (or "-" for none to check).
expect_error() {
  local code=$1 text=$2 output=$3
  shift 4
  "$volscope" "$@" >"$work/stdout" 2>"$work/stderr"
  local rc=$?
  local lines
  lines=$(wc -l <"$work/stderr")
  if [ "$rc" -ne "$code" ]; then fail "volscope $* exited $rc, wanted $code: $(cat "$work/stderr")"; return; fi
  if [ "$lines" -ne 1 ]; then fail "volscope $* printed $lines error lines: $(cat "$work/stderr")"; return; fi
  if ! grep -qF -- "$text" "$work/stderr"; then fail "volscope $*: error lacks '$text': $(cat "$work/stderr")"; return; fi
  if [ "$output" != "-" ] && ls "$output"* >/dev/null 2>&1; then fail "volscope $* left $(ls "$output"*)"; return; fi
  pass
}

expect_ok() {
  if "$volscope" "$@" >"$work/stdout" 2>"$work/stderr"; then pass; else fail "volscope $* failed: $(cat "$work/stderr")"; fi
}

# --- Generated volumes and a round trip through convert ---
expect_ok generate marschner-lobb ml.nrrd --size 24
expect_ok generate ball ball.nrrd --size 20
expect_ok info ml.nrrd
grep -q "24 x 24 x 24" stdout && pass || fail "info ml.nrrd: $(cat stdout)"
expect_ok convert ml.nrrd ml-raw.nrrd --raw-encoding
"$volscope" info --json ml.nrrd | sed 's/"file":"[^"]*",//' >a.json
"$volscope" info --json ml-raw.nrrd | sed 's/"file":"[^"]*",//' >b.json
cmp -s a.json b.json && pass || fail "convert changed the volume: $(cat a.json) vs $(cat b.json)"

# --- Rendering, stats, sessions ---
expect_ok render ml.nrrd --preset marschner-lobb --size 48x40 --output ml.png --stats --save-session s.json
python3 -c 'import json,sys; j=json.loads(open(sys.argv[1]).read().splitlines()[-1]); assert j["samples_taken"] > 0 and j["width"] == 48' stdout \
  && pass || fail "--stats is not a JSON line with samples: $(cat stdout)"
expect_ok render --session s.json --output ml-again.png
expect_ok compare ml.png ml-again.png --max-rmse 0
expect_ok render ml.nrrd --preset marschner-lobb --size 48x40 --azimuth 40 --output ml-turned.png
"$volscope" compare ml.png ml-turned.png --max-rmse 1e-6 >/dev/null 2>&1
[ $? -eq 1 ] && pass || fail "compare --max-rmse did not fail on different images"
expect_ok render ball.nrrd --preset marschner-lobb --mode mip --projection perspective --size 32x32 --output mip.exr

# --- Bad input: one line, the file named, the right exit code, no output ---
expect_error 3 "missing.nrrd" out.png -- render missing.nrrd --output out.png
head -c 300 ml.nrrd >truncated.nrrd
expect_error 3 "truncated.nrrd" out.png -- render truncated.nrrd --output out.png
printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw\n\n' >huge.nrrd
expect_error 3 "huge.nrrd" - -- info huge.nrrd
printf 'NRRD0004\ntype: quaternion\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n' >type.nrrd
expect_error 3 "type.nrrd" - -- info type.nrrd
printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nencoding: bzip2\n\n' >enc.nrrd
expect_error 3 "enc.nrrd" - -- info enc.nrrd
printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nspacings: 1 0 1\nencoding: raw\n\n1234567890123456' >spacing.nrrd
expect_error 3 "spacing.nrrd" - -- info spacing.nrrd
python3 -c 'import struct,sys; open("nan.raw","wb").write(struct.pack("<8f",1,2,float("nan"),4,5,6,float("inf"),8))'
expect_error 3 "nan.raw" out.png -- render nan.raw --raw-dims 2,2,2 --raw-type float32 --output out.png
expect_ok info nan.raw --raw-dims 2,2,2 --raw-type float32 --replace-nonfinite 0
expect_error 3 "nan.raw" - -- info nan.raw --raw-dims 3,2,2 --raw-type float32
echo "not a volume" >notes.txt
expect_error 3 "notes.txt" - -- info notes.txt
expect_error 2 "ct-bone" out.png -- render ml.nrrd --preset no-such-preset --output out.png
expect_error 4 "no-such-dir" - -- render ml.nrrd --output no-such-dir/out.png
expect_error 4 "out.bmp" out.bmp -- render ml.nrrd --size 8x8 --output out.bmp
expect_error 2 "--size" out.png -- render ml.nrrd --size 0x0 --output out.png
expect_error 2 "--mode" out.png -- render ml.nrrd --mode bogus --output out.png
expect_error 2 "unknown renderer" out.png -- render ml.nrrd --renderer bogus --output out.png
echo '{"opacity": [[0,' >bad-tf.json
expect_error 3 "bad-tf.json" out.png -- render ml.nrrd --tf bad-tf.json --output out.png
expect_error 3 "nothing.json" out.png -- render --session nothing.json --output out.png

# --- The CT head, when the data is here ---
ct=""
for f in /usr/share/doc/invesalius-examples/examples/Cranium.inv3 "$source_dir/data/Cranium.inv3"; do
  [ -f "$f" ] && ct=$f && break
done
if [ -n "$ct" ]; then
  expect_ok info "$ct"
  grep -q "256 x 256 x 108" stdout && grep -q "0.957031 x 0.957031 x 1.5" stdout && grep -q "range: *-1024 .. 2986" stdout \
    && pass || fail "info on the CT head: $(cat stdout)"
else
  echo "SKIP: the CT head is absent (scripts/fetch-data.sh fetches it)"
fi

echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
