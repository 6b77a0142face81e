#!/usr/bin/env bash
# The volscope command line end to end: real runs of the binary, bad input of every kind (one-line error naming the
# file, the documented exit code, no output file left behind), round trips through convert and sessions.
# Usage: cli_test.sh VOLSCOPE_BINARY SOURCE_DIR
set -u
volscope=$(readlink -f "$1")
source_dir=$(readlink -f "$2")
# shellcheck source=shell_harness.sh
. "$(dirname "$(readlink -f "$0")")/shell_harness.sh"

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
# convert --resample: the same box at another sampling (spacing 24/12 = 2x), and bad sizes are usage errors.
expect_ok convert ml.nrrd ml-12.nrrd --raw-encoding --resample 12x12x6
"$volscope" info --json ml-12.nrrd >c.json
python3 - a.json c.json <<'PY' && pass || fail "convert --resample: $(cat c.json) from $(cat a.json)"
import json, sys
a, c = (json.load(open(f)) for f in sys.argv[1:3])
assert c["dims"] == [12, 12, 6], c["dims"]
for axis, n in enumerate((12, 12, 6)):
    s = a["spacing"][axis] * a["dims"][axis] / n
    assert abs(c["spacing"][axis] - s) < 1e-9, (axis, c["spacing"], s)
    # The box's lower corner (origin - spacing / 2 along an identity direction) stays.
    assert abs((c["origin"][axis] - c["spacing"][axis] / 2) - (a["origin"][axis] - a["spacing"][axis] / 2)) < 1e-9
assert a["range"][0] <= c["range"][0] <= c["range"][1] <= a["range"][1]  # trilinear: no new extremes
PY
for bad in 12x12 0x4x4 4x4x4x4 abc 4x-4x4 100000x4x4; do
  expect_error 2 "--resample" bad.nrrd -- convert ml.nrrd bad.nrrd --resample "$bad"
done
# A size the machine cannot hold (2^39 float voxels: 2 TiB) is refused before anything is allocated or written.
expect_error 3 "more than volscope's limit" bad.nrrd -- convert ml.nrrd bad.nrrd --resample 8192x8192x8192

# Every reader round-trips through convert: the same geometry, range and rendered image after NRRD and back.
python3 - <<'PY'
import gzip, struct
dims = (5, 4, 3)
values = [((i * 7 + j * 3 + k * 11) % 17) * 10 - 40 for k in range(3) for j in range(4) for i in range(5)]
data = struct.pack("<%dh" % len(values), *values)
with open("v.mha", "wb") as f:
    f.write(b"ObjectType = Image\nNDims = 3\nDimSize = 5 4 3\nElementType = MET_SHORT\n"
            b"ElementSpacing = 0.5 0.75 2\nOffset = 10 -20 30\nTransformMatrix = 0 1 0 -1 0 0 0 0 1\n"
            b"BinaryDataByteOrderMSB = False\nElementDataFile = LOCAL\n" + data)
hdr = bytearray(348)
struct.pack_into("<i", hdr, 0, 348)
struct.pack_into("<8h", hdr, 40, 3, 5, 4, 3, 1, 1, 1, 1)
struct.pack_into("<hh", hdr, 70, 4, 16)                   # datatype int16, 16 bits
struct.pack_into("<8f", hdr, 76, 1, 0.5, 0.75, 2, 1, 1, 1, 1)
struct.pack_into("<f", hdr, 108, 352)                    # vox_offset
struct.pack_into("<ff", hdr, 112, 2.0, -100.0)           # scl_slope, scl_inter
hdr[123] = 2                                             # xyzt_units: mm
struct.pack_into("<hh", hdr, 252, 0, 1)                  # qform_code 0, sform_code 1
struct.pack_into("<4f", hdr, 280, -0.5, 0, 0, 12)       # srow_x
struct.pack_into("<4f", hdr, 296, 0, 0.75, 0, -8)       # srow_y
struct.pack_into("<4f", hdr, 312, 0, 0, 2, 4)           # srow_z
hdr[344:348] = b"n+1\0"
with gzip.open("v.nii.gz", "wb") as f:
    f.write(bytes(hdr) + b"\0\0\0\0" + data)
open("v.raw", "wb").write(data)
PY
for f in v.mha v.nii.gz "v.raw --raw-dims 5,4,3 --raw-type int16 --raw-spacing 0.5,0.75,2"; do
  # shellcheck disable=SC2086
  set -- $f
  name=$1; shift
  if "$volscope" convert "$name" "$name.nrrd" "$@" 2>stderr; then
    "$volscope" info --json "$name" "$@" | sed 's/"file":"[^"]*",//; s/"description":"[^"]*",//' >a.json
    "$volscope" info --json "$name.nrrd" | sed 's/"file":"[^"]*",//; s/"description":"[^"]*",//' >b.json
    "$volscope" render "$name" "$@" --preset ct-bone --mode mip --size 24x24 --output a.exr 2>/dev/null
    "$volscope" render "$name.nrrd" --preset ct-bone --mode mip --size 24x24 --output b.exr 2>/dev/null
    if cmp -s a.json b.json && "$volscope" compare a.exr b.exr --max-rmse 0 >/dev/null; then pass
    else fail "convert $name changed it: $(cat a.json) vs $(cat b.json)"; fi
  else
    fail "convert $name: $(cat stderr)"
  fi
done
"$volscope" info --json v.nii.gz.nrrd | grep -q '"range":\[-180.0,140.0\]' && pass || fail "NIfTI scl_slope/scl_inter not applied: $("$volscope" info --json v.nii.gz.nrrd)"

# --- Rendering, stats, sessions ---
expect_ok render ml.nrrd --preset marschner-lobb --size 48x40 --renderer reference --output ml.png --stats --save-session s.json
python3 -c 'import json,sys; j=json.loads(open(sys.argv[1]).read().splitlines()[-1]); assert j["samples_taken"] > 0 and j["width"] == 48' stdout \
  && pass || fail "--stats is not a JSON line with samples: $(cat stdout)"
expect_ok render --session s.json --output ml-again.png
expect_ok compare ml.png ml-again.png --max-rmse 0
expect_ok render ml.nrrd --preset marschner-lobb --size 48x40 --azimuth 40 --output ml-turned.png
"$volscope" compare ml.png ml-turned.png --max-rmse 1e-6 >/dev/null 2>&1
[ $? -eq 1 ] && pass || fail "compare --max-rmse did not fail on different images"
expect_ok render ball.nrrd --preset marschner-lobb --mode mip --projection perspective --size 32x32 --output mip.exr
expect_ok render ball.nrrd --preset marschner-lobb --size 96x96 --orientation-marker --output marker.png
expect_ok render ball.nrrd --preset marschner-lobb --size 96x96 --output plain.png
"$volscope" compare marker.png plain.png --max-rmse 1e-9 >/dev/null 2>&1
[ $? -eq 1 ] && pass || fail "--orientation-marker drew nothing"
# --legend draws its bars onto the PNG (legend_test reads their colours and length); sessions keep it.
expect_ok render ball.nrrd --preset marschner-lobb --size 96x96 --legend --output legend.png --save-session legend.json
"$volscope" compare legend.png plain.png --max-rmse 1e-9 >/dev/null 2>&1
[ $? -eq 1 ] && pass || fail "--legend drew nothing"
grep -q '"legend": true' legend.json && pass || fail "the session lost --legend: $(grep legend legend.json)"
expect_ok render --session legend.json --output legend-again.png
expect_ok compare legend.png legend-again.png --max-rmse 0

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
expect_error 2 "one of draft, normal, high" out.png -- render ml.nrrd --quality ultra --output out.png
expect_error 2 "need --post-classified" out.png -- render ml.nrrd --renderer shearwarp --intermediate-slices 2 --output out.png
expect_error 2 "--gpu-memory" out.png -- render ml.nrrd --renderer raymarch --gpu-memory -1 --output out.png
expect_error 2 "--gpu-memory" out.png -- render ml.nrrd --renderer slice --gpu-memory 99999999 --output out.png
expect_ok render ml.nrrd --preset marschner-lobb --size 32x32 --renderer splat --splat-radius 1.6 --output splat.png
expect_ok render ml.nrrd --preset marschner-lobb --size 32x32 --renderer fourier --mode average --output fourier.png
expect_error 2 "--mode average" out.png -- render ml.nrrd --renderer fourier --output out.png
expect_error 2 "--fourier-filter" out.png -- render ml.nrrd --renderer fourier --mode average --fourier-filter cubic --output out.png
expect_error 2 "--splat-radius" out.png -- render ml.nrrd --renderer splat --splat-radius 0.1 --output out.png
expect_error 2 "composites only" out.png -- render ml.nrrd --renderer splat --mode mip --output out.png
# Every number is checked: finite and in its range (render/render_options.h), and a step too fine for the volume.
expect_error 2 "--elevation" out.png -- render ml.nrrd --elevation nan --output out.png
expect_error 2 "--zoom" out.png -- render ml.nrrd --zoom inf --output out.png
expect_error 2 "--azimuth" out.png -- render ml.nrrd --azimuth -inf --output out.png
expect_error 2 "2^24" out.png -- render ml.nrrd --step 1e-9 --output out.png
expect_error 2 "--step" out.png -- render ml.nrrd --step nan --output out.png
expect_error 2 "--termination-alpha" out.png -- render ml.nrrd --termination-alpha 0 --output out.png
expect_error 2 "--threads" out.png -- render ml.nrrd --threads -2 --output out.png
expect_error 2 "--opacity-threshold" out.png -- render ml.nrrd --opacity-threshold 1e999 --output out.png
# Experiments live under --x- only.
expect_error 2 "8-bit-target" out.png -- render ml.nrrd --renderer slice --8-bit-target --output out.png
"$volscope" render --help >help.txt
grep -q -- "--x-8-bit-target" help.txt && grep -q "Experimental (unstable)" help.txt && pass || fail "render --help lacks the experimental group"
grep -q -- "--step NUMBER .*Default 0.125" help.txt && grep -q -- "--no-empty-space-skipping" help.txt \
  && pass || fail "render --help lacks the table's defaults: $(grep -- --step help.txt)"
printf '{"volume": "ml.nrrd", "render": {"step": -1}}' >bad-step.json
expect_error 2 "render.step" out.png -- render --session bad-step.json --output out.png
printf '{"volume": "ml.nrrd", "camera": {"zoom": 1e999}}' >bad-zoom.json
expect_error 3 "bad-zoom.json" out.png -- render --session bad-zoom.json --output out.png

# Sessions keep every render option: render, --save-session, render from it: the same image bit for bit, for each
# renderer and its knobs (the GL ones where this machine has a context).
roundtrip() {
  local name=$1
  shift
  if ! "$volscope" render ball.nrrd --size 40x32 --azimuth 25 --elevation 10 "$@" --output "rt-$name-a.exr" \
      --save-session "rt-$name.json" >/dev/null 2>"rt-$name.err"; then
    if grep -q "OpenGL\|EGL\|OSMesa" "rt-$name.err"; then echo "SKIP: session round trip $name: no GL"; return; fi
    fail "render $name: $(cat "rt-$name.err")"
    return
  fi
  # (The EXR files' headers carry their time of writing: compare the pixels, and want no difference at all.)
  if "$volscope" render --session "rt-$name.json" --output "rt-$name-b.exr" 2>"rt-$name.err" &&
    "$volscope" compare "rt-$name-a.exr" "rt-$name-b.exr" --tolerance 0 | grep -q "^rmse 0  .* max 0  "; then pass
  else fail "session round trip $name changed the image: $(cat "rt-$name.err") $("$volscope" compare "rt-$name-a.exr" "rt-$name-b.exr")"; fi
}
roundtrip reference --renderer reference --step 0.3 --early-termination --termination-alpha 0.9 --mode mip
roundtrip shearwarp --renderer shearwarp --opacity-threshold 0.02 --threads 1 --background 0.1,0.2,0.3
roundtrip shearwarp-high --renderer shearwarp --quality high --intermediate-slices 3
roundtrip raymarch-draft --renderer raymarch --quality draft --step 0.4
roundtrip splat --renderer splat --splat-radius 1.8 --splat-sigma 0.6 --splat-sheet 0.8
roundtrip fourier --renderer fourier --mode average --fourier-filter keys --fourier-padding 2
roundtrip raymarch --renderer raymarch --jitter --seed 9 --step 0.4 --no-empty-space-skipping
roundtrip raymarch-preint --renderer raymarch --preintegration --step 0.7 --projection perspective --filtering exact
roundtrip slice --renderer slice --back-to-front --preintegration --step 0.6
roundtrip slice-x --renderer slice --x-8-bit-target --x-slice-proxy vertex --step 0.5
# Clipping planes (issue 31): kept by sessions, and they change the image; bad ones and fourier are usage errors.
roundtrip clip --renderer reference --step 0.5 --clip-plane 10,10,10,1,0,0.3 --clip-plane 0,0,14,0,0,-1
grep -q '"clipPlanes": \[' rt-clip.json && pass || fail "the session lacks the clip planes: $(cat rt-clip.json)"
"$volscope" render ball.nrrd --size 40x32 --azimuth 25 --elevation 10 --renderer reference --step 0.5 \
  --output rt-unclipped.exr 2>/dev/null
"$volscope" compare rt-clip-a.exr rt-unclipped.exr --tolerance 0 | grep -q "^rmse 0 " &&
  fail "--clip-plane changed nothing" || pass
expect_error 2 "non-zero normal" out.png -- render ball.nrrd --clip-plane 1,2,3,0,0,0 --output out.png
expect_error 2 "--clip-plane must be x,y,z,nx,ny,nz" out.png -- render ball.nrrd --clip-plane nan,0,0,1,0,0 --output out.png
expect_error 2 "at most 6 clip planes" out.png -- render ball.nrrd --clip-plane 0,0,0,1,0,0 --clip-plane 0,0,0,1,0,0 \
  --clip-plane 0,0,0,1,0,0 --clip-plane 0,0,0,1,0,0 --clip-plane 0,0,0,1,0,0 --clip-plane 0,0,0,1,0,0 \
  --clip-plane 0,0,0,1,0,0 --output out.png
expect_error 2 "fourier renderer does not clip" out.png -- render ball.nrrd --renderer fourier --mode average \
  --clip-plane 0,0,0,1,0,0 --output out.png
# Shadows and a directional light (issue 28): kept by sessions, and a light that changes the image.
roundtrip shadows --renderer reference --step 0.5 --shadows --light-direction 1,-1,1
roundtrip slice-shadows --renderer slice --shadows --light-direction -1,-0.5,1 --x-light-buffer 64 --x-shadow-batch 2
grep -q '"headlight": false' rt-shadows.json && grep -q '"shadows": true' rt-shadows.json && pass ||
  fail "the session lacks the light or shadows: $(cat rt-shadows.json)"
"$volscope" render ball.nrrd --size 40x32 --azimuth 25 --elevation 10 --renderer reference --step 0.5 \
  --light-direction 1,-1,1 --output rt-unshadowed.exr 2>/dev/null
"$volscope" compare rt-shadows-a.exr rt-unshadowed.exr --tolerance 0 | grep -q "^rmse 0 " &&
  fail "--shadows changed nothing" || pass
for bad in 0,0,0 1,2 nan,0,1 inf,1,1 1,1,1,1 a,b,c; do
  expect_error 2 "--light-direction" out.png -- render ball.nrrd --size 8x8 --light-direction "$bad" --output out.png
done
expect_error 2 "--shadows is drawn by the reference, slice, raymarch renderers, not by shearwarp" out.png -- \
  render ball.nrrd --size 8x8 --renderer shearwarp --shadows --output out.png
# Translucency, light intensity and ambient (issue 28): kept by sessions; each changes the shadowed image; out of range
# or on a renderer that does not draw translucency, a usage error.
roundtrip translucent --renderer reference --step 0.5 --shadows --light-direction 1,-1,1 --translucency 0.6 \
  --ambient 3 --light-intensity 1.5
grep -q '"translucency": 0.6' rt-translucent.json && grep -q '"ambient": 3' rt-translucent.json &&
  grep -q '"lightIntensity": 1.5' rt-translucent.json && pass ||
  fail "the session lacks translucency, ambient or light intensity: $(cat rt-translucent.json)"
for knob in "--translucency 0.6" "--ambient 3" "--light-intensity 1.5"; do
  # shellcheck disable=SC2086 # the knob is an option and its value
  "$volscope" render ball.nrrd --size 40x32 --azimuth 25 --elevation 10 --renderer reference --step 0.5 --shadows \
    --light-direction 1,-1,1 $knob --output rt-knob.exr 2>/dev/null
  "$volscope" compare rt-shadows-a.exr rt-knob.exr --tolerance 0 | grep -q "^rmse 0 " &&
    fail "$knob changed nothing" || pass
done
for bad in "--translucency 1.5" "--translucency -0.1" "--translucency nan" "--ambient 11" "--light-intensity -1"; do
  # shellcheck disable=SC2086
  expect_error 2 "${bad%% *}" out.png -- render ball.nrrd --size 8x8 $bad --output out.png
done
expect_error 2 "--translucency is drawn by the reference, slice, raymarch renderers, not by shearwarp" out.png -- \
  render ball.nrrd --size 8x8 --renderer shearwarp --shadows --translucency 0.5 --output out.png
printf '{"volume": "ball.nrrd", "lights": [{"direction": [0, 0, 0]}]}' >bad-light.json
expect_error 2 "light direction" out.png -- render --session bad-light.json --output out.png
# A knob the session carries is not silently lost: the splat session rendered with the default kernel differs.
"$volscope" render ball.nrrd --size 40x32 --azimuth 25 --elevation 10 --renderer splat --output rt-splat-default.exr 2>/dev/null
"$volscope" compare rt-splat-a.exr rt-splat-default.exr --tolerance 0 | grep -q "^rmse 0 " && fail "the splat knobs changed nothing, so the round trip proves nothing" || pass
grep -q '"splatRadius": 1.8' rt-splat.json && pass || fail "the session lacks splatRadius: $(cat rt-splat.json)"

# volscope bench is its own program (volscope-bench), and the product links neither of its peers.
"$volscope" bench --help >bench-help.txt 2>&1 && grep -q -- "--quick" bench-help.txt && pass || fail "volscope bench --help: $(cat bench-help.txt)"
if command -v ldd >/dev/null; then
  ldd "$volscope" | grep -qiE "libvolpack|libbenchmark" && fail "volscope links a peer: $(ldd "$volscope" | grep -iE 'volpack|benchmark')" || pass
fi

echo '{"opacity": [[0,' >bad-tf.json
expect_error 3 "bad-tf.json" out.png -- render ml.nrrd --tf bad-tf.json --output out.png
expect_error 3 "nothing.json" out.png -- render --session nothing.json --output out.png

# --- Slice views ---
expect_ok slice ml.nrrd --axis coronal --window-preset bone --slab 0.5 --slab-mode average --output cor.png
[ -s cor.png ] && pass || fail "slice wrote no image"
expect_error 2 "--axis" out.png -- slice ml.nrrd --axis oblique --output out.png
expect_error 2 "--index" out.png -- slice ml.nrrd --index 999 --output out.png
expect_error 2 "window-preset" out.png -- slice ml.nrrd --window-preset liver --output out.png
expect_error 3 "missing.nrrd" out.png -- slice missing.nrrd --output out.png

# --- suggest-tf: Kindlmann & Durkin boundaries as a TF preset that render reads back ---
expect_ok suggest-tf ball.nrrd --output suggested.json
grep -q '"sigma_mm"' stdout && grep -q '"peak_value"' stdout && pass || fail "suggest-tf summary: $(cat stdout)"
expect_ok render ball.nrrd --tf suggested.json --renderer reference --size 16x16 --output suggested.png
expect_error 3 "missing.nrrd" suggested-missing.json -- suggest-tf missing.nrrd --output suggested-missing.json
expect_error 4 "no-such-dir" - -- suggest-tf ball.nrrd --output no-such-dir/tf.json
expect_error 2 "peak" suggested-bad.json -- suggest-tf ball.nrrd --output suggested-bad.json --peak 0
expect_error 2 ".json" suggested.txt -- suggest-tf ball.nrrd --output suggested.txt
printf 'not a volume' >junk.nrrd
expect_error 3 "junk.nrrd" suggested-junk.json -- suggest-tf junk.nrrd --output suggested-junk.json

# --- No OpenGL: a GL renderer asked for by name fails clearly (exit 5); auto falls back to the reference ---
export VOLSCOPE_EGL_LIBRARY=/nonexistent/libEGL.so.1 VOLSCOPE_OSMESA_LIBRARY=/nonexistent/libOSMesa.so.8
expect_error 5 "EGL" out.png -- render ml.nrrd --renderer raymarch --size 8x8 --output out.png
expect_ok render ml.nrrd --preset marschner-lobb --size 48x40 --output ml-auto.png
expect_ok compare ml.png ml-auto.png --max-rmse 0   # ml.png came from auto too: with GL absent it is the reference
unset VOLSCOPE_EGL_LIBRARY VOLSCOPE_OSMESA_LIBRARY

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

finish
