#!/usr/bin/env bash
# `volscope bench` end to end on a tiny case: the CSV and JSON have the documented columns and finite numbers, the
# skip and latency tables are filled and hold no violation, a rerun reads the cached references instead of
# rendering them again, and bad options are usage errors (exit 2, one line). Timings are not checked (speed belongs
# in the benchmark itself).
# With the CT head and VolPack, the VolPack peer's ratio also comes from paired rounds.
# Usage: bench_test.sh VOLSCOPE_BINARY [SOURCE_DIR]
set -u
volscope=$(readlink -f "$1")
source_dir=$(readlink -f "${2:-.}")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
failed=0
fail() { echo "FAIL: $*"; failed=$((failed + 1)); }

tiny=(bench --quick --scenes marschner-lobb --synthetic-size 20 --size 40 --frames 2 --max-seconds 1 --output out)
if ! "$volscope" "${tiny[@]}" >stdout 2>stderr; then
  fail "volscope ${tiny[*]} failed: $(cat stderr)"
else
  /usr/bin/python3 - out <<'PY' || fail "the outputs are not what they should be (above)"
import csv, json, math, sys
out = sys.argv[1]
errors = []
with open(out + "/results.csv", newline="") as f:
    rows = list(csv.DictReader(f))
need = ["scene", "view", "renderer", "settings", "mode", "median_ms", "rmse", "psnr", "ssim", "max_abs", "frames",
        "first_frame_ms", "upload_ms", "classify_ms"]
missing = [c for c in need if c not in (rows[0].keys() if rows else [])]
if missing or not rows:
    errors.append("results.csv lacks columns %s or rows" % missing)
renderers = {r["renderer"] for r in rows}
for name in ("reference", "shearwarp"):  # the CPU renderers always run; raymarch only where GL works
    if name not in renderers:
        errors.append("no %s rows" % name)
for r in rows:
    for c in ("median_ms", "rmse", "psnr", "ssim", "max_abs"):
        if not math.isfinite(float(r[c])):
            errors.append("%s %s: %s is %s" % (r["renderer"], r["settings"], c, r[c]))
    if not (float(r["median_ms"]) > 0 and 0 <= float(r["rmse"]) <= 1 and -1 <= float(r["ssim"]) <= 1):
        errors.append("out of range: %s" % r)
    if int(r["frames"]) < 2:
        errors.append("fewer than 2 timed frames: %s" % r)
    if r["scene"] != "marschner-lobb" or r["view"] != "az45":
        errors.append("a row for a scene or view not asked for: %s" % r)
    # Fourier draws line integrals only, measured against the reference's average mode (on an x-ray ramp TF, which
    # shows the mean: not the background everywhere); every other renderer composites.
    if r["mode"] != ("average" if r["renderer"] == "fourier" else "composite"):
        errors.append("wrong compositing mode: %s" % r)
    if r["renderer"] == "fourier" and not float(r["rmse"]) > 0:
        errors.append("a Fourier image equal to its reference to the bit: both are the background? %s" % r)
j = json.load(open(out + "/results.json"))
if len(j["results"]) != len(rows):
    errors.append("results.json has %d results, the CSV %d" % (len(j["results"]), len(rows)))
for key in ("command", "machine", "skips", "latency", "ratios"):
    if key not in j:
        errors.append("results.json lacks %s" % key)
with open(out + "/skips.csv", newline="") as f:
    skips = list(csv.DictReader(f))
for name in ("reference", "shearwarp"):
    measured = [s for s in skips if s["renderer"] == name and s["note"] != "not switchable"]
    if not measured:
        errors.append("no skip row for %s" % name)
    for s in measured:
        if not (float(s["speed_up"]) > 0 and math.isfinite(float(s["rmse_added"]))):
            errors.append("bad skip row %s" % s)
with open(out + "/latency.csv", newline="") as f:
    latency = list(csv.DictReader(f))
if {l["event"] for l in latency} != {"camera move", "camera move again", "tf edit"}:
    errors.append("latency.csv lacks an event: %s" % latency)
for l in latency:
    if "VIOLATION" in l["verdict"]:
        errors.append("latency: %s" % l)
    # Every renderer that keeps state between frames says what it redid (the reference keeps nothing).
    if not l["renderer"].startswith("reference") and l["verdict"] != "ok":
        errors.append("latency not reported: %s" % l)
print("\n".join(errors))
sys.exit(1 if errors else 0)
PY
  # The harness's records: one a measurement (and the skips, latency, ratios), each one the generator accepts.
  sweeps=$(grep -c '"section": *"sweep"' out/records.jsonl)
  rows=$(($(wc -l <out/results.csv) - 1))
  [ "$sweeps" -eq "$rows" ] || fail "records.jsonl has $sweeps sweep records, results.csv $rows rows"
  /usr/bin/python3 "$source_dir/scripts/bench_report.py" out/records.jsonl >page.md 2>page.err ||
    fail "bench_report.py refused records.jsonl: $(cat page.err)"
  grep -q "^### marschner-lobb: time and error per renderer (view az45, 40x40)" page.md ||
    fail "the generated page lacks the scene's table: $(head -20 page.md)"
  # Not a terminal: the progress comes as ten lines, the last at the last step.
  progress=$(grep -c "^volscope bench: [0-9]*/[0-9]* " stderr)
  [ "$progress" -eq 10 ] || fail "expected 10 progress lines on a non-terminal stderr, found $progress: $(cat stderr)"
  grep -q "^volscope bench: \([0-9]*\)/\1 " stderr || fail "no progress line for the last step: $(cat stderr)"
  # One reference per compositing mode the sweeps use: composite, and average for the Fourier renderer.
  cached=$(ls out/reference_cache | wc -l)
  [ "$cached" -eq 2 ] || fail "expected 2 cached references (composite, average), found $cached"
  before=$(stat -c %Y out/reference_cache/*.exr)
  sleep 1
  "$volscope" "${tiny[@]}" --renderers shearwarp >stdout2 2>stderr2 || fail "rerun failed: $(cat stderr2)"
  [ "$(stat -c %Y out/reference_cache/*.exr)" = "$before" ] || fail "the rerun rendered the reference again"
  if /usr/bin/python3 -c 'import matplotlib' 2>/dev/null; then
    [ -s out/plot.png ] || fail "no plot.png although matplotlib is installed"
  fi
fi

# The VolPack peer, on the 8-bit CT scene: its ratio row has the paired rounds' figure beside the plain one.
ct=""
for f in "$source_dir/data/Cranium.inv3" /usr/share/doc/invesalius-examples/examples/Cranium.inv3; do
  [ -f "$f" ] && ct=$f && break
done
peers=(bench --scenes ct-u8-ramp --renderers shearwarp --views az45 --size 64 --frames 2 --max-seconds 1 --peers
       --output peers_out)
if [ -z "$ct" ]; then
  echo "SKIP: the VolPack peer's paired rounds (no CT head; scripts/fetch-data.sh fetches it)"
elif ! "$volscope" "${peers[@]}" --ct "$ct" >stdout 2>stderr; then
  fail "volscope ${peers[*]} failed: $(cat stderr)"
elif grep -q "VolPack peer skipped" stderr; then
  echo "SKIP: the VolPack peer's paired rounds ($(grep "VolPack peer skipped" stderr))"
else
  /usr/bin/python3 - peers_out <<'PY' || fail "the VolPack ratio rows are not what they should be (above)"
import csv, json, math, sys
out = sys.argv[1]
errors = []
with open(out + "/ratios.csv", newline="") as f:
    rows = [r for r in csv.DictReader(f) if r["peer"].startswith("volpack")]
if not rows:
    errors.append("no VolPack row in ratios.csv")
for r in rows:
    if int(r["paired_rounds"]) < 3 or int(r["paired_frames_per_round"]) < 1:
        errors.append("no paired rounds: %s" % r)
    elif not (math.isfinite(float(r["paired_ratio"])) and float(r["paired_ratio"]) > 0):
        errors.append("bad paired ratio: %s" % r)
j = json.load(open(out + "/results.json"))
if not any(x.get("paired_rounds", 0) >= 3 for x in j["ratios"]):
    errors.append("results.json's ratios lack the paired rounds: %s" % j["ratios"])
if "paired (rounds x frames)" not in open(out + "/summary.md").read():
    errors.append("summary.md's ratio table lacks the paired column")
print("\n".join(errors))
sys.exit(1 if errors else 0)
PY
fi

# The scaling benchmark at two tiny sizes (and one image size more, the other taken from the volume sweep): the CSV
# has one row per renderer and cell, every measured value is finite and positive, a skipped cell says why, the
# Markdown has the exponent tables, and a rerun reuses the cached volumes.
"$volscope" generate ball scaling-source.nrrd --size 16 >/dev/null 2>&1 || fail "generate ball failed"
scaling=(bench --scaling --ct scaling-source.nrrd --sizes 12x12x8,20x20x10 --size 32 --pixel-volume 12x12x8
         --no-peers --no-plot --budget 60 --cache scaling_cache --output scaling_out)
if ! "$volscope" "${scaling[@]}" --pixel-sizes 24,32 >stdout 2>stderr; then
  fail "volscope ${scaling[*]} failed: $(cat stderr)"
else
  /usr/bin/python3 - scaling_out <<'PY' || fail "scaling.csv is not what it should be (above)"
import csv, math, sys
out = sys.argv[1]
errors = []
with open(out + "/scaling.csv", newline="") as f:
    rows = list(csv.DictReader(f))
costs = ["read_ms", "preprocess_ms", "first_frame_ms", "steady_ms", "tf_edit_ms", "camera_move_ms", "peak_rss_mib"]
need = ["sweep", "renderer", "volume", "voxels", "width", "height", "pixels", "status", "steady_frames", "note"] + costs
if not rows or [c for c in need if c not in rows[0]]:
    errors.append("scaling.csv lacks columns: %s" % [c for c in need if not rows or c not in rows[0]])
renderers = ["raymarch", "slice", "shearwarp", "splat", "fourier", "reference"]
cells = {(r["sweep"], r["renderer"], r["volume"], r["width"]) for r in rows}
wanted = {("voxels", n, v, "32") for n in renderers for v in ("12x12x8", "20x20x10")} | \
         {("pixels", n, "12x12x8", w) for n in renderers for w in ("24", "32")}
if cells != wanted or len(rows) != len(wanted):
    errors.append("cells %s, wanted %s" % (sorted(cells), sorted(wanted)))
for r in rows:
    if r["status"] == "ok":
        for c in costs:
            if not (math.isfinite(float(r[c])) and float(r[c]) > 0):
                errors.append("%s: %s is %s" % (r["renderer"], c, r[c]))
        if int(r["steady_frames"]) < 1:
            errors.append("no steady frame: %s" % r)
    elif r["status"] != "skipped" or not r["note"]:
        errors.append("a cell neither measured nor skipped with a reason: %s" % r)
    # The CPU renderers run anywhere; the GL ones may be skipped where no context can be made.
    if r["renderer"] in ("shearwarp", "splat", "reference") and r["status"] != "ok":
        errors.append("a CPU renderer's cell was skipped: %s" % r)
    if int(r["voxels"]) != math.prod(int(d) for d in r["volume"].split("x")):
        errors.append("voxels do not match the volume: %s" % r)
# The image sweep's 32 px cell is the volume sweep's, when measured there: the same figures.
for n in renderers:
    a = [r for r in rows if r["renderer"] == n and r["volume"] == "12x12x8" and r["width"] == "32"]
    if len(a) == 2 and a[0]["status"] == "ok" and [a[0][c] for c in costs] != [a[1][c] for c in costs]:
        errors.append("the shared cell differs between the sweeps: %s" % a)
md = open(out + "/scaling.md").read()
for text in ("Fitted exponent p of cost ~ voxels^p", "Fitted exponent p of cost ~ pixels^p", "| shearwarp |"):
    if text not in md:
        errors.append("scaling.md lacks '%s'" % text)
print("\n".join(errors))
sys.exit(1 if errors else 0)
PY
  [ "$(wc -l <scaling_out/scaling.jsonl)" -eq 24 ] || fail "scaling.jsonl has not one record a cell"
  /usr/bin/python3 "$source_dir/scripts/bench_report.py" scaling_out/scaling.jsonl >scaling_page.md 2>page.err ||
    fail "bench_report.py refused scaling.jsonl: $(cat page.err)"
  grep -q "Fitted exponent p of cost ~ voxels^p" scaling_page.md || fail "the generated page lacks the exponents"
  grep -q "^volscope bench --scaling: \[24/24\]" stderr || fail "no progress line for the last cell: $(tail -3 stderr)"
  before=$(stat -c %Y scaling_cache/*.nrrd)
  "$volscope" "${scaling[@]}" --renderers shearwarp --pixel-sizes none >stdout2 2>stderr2 || fail "rerun failed: $(cat stderr2)"
  [ "$(stat -c %Y scaling_cache/*.nrrd)" = "$before" ] || fail "the rerun resampled the volumes again"
  grep -q "making" stderr2 && fail "the rerun made a volume: $(cat stderr2)"
fi
for bad in "--sizes 12x12" "--sizes 1x4x4" "--budget 0" "--renderers nope" "--pixel-sizes 8" "--gl vulkan"; do
  # shellcheck disable=SC2086
  "$volscope" bench --scaling --ct scaling-source.nrrd --cache scaling_cache --output bad_scaling $bad >stdout 2>stderr
  rc=$?
  [ $rc -eq 2 ] && [ "$(wc -l <stderr)" -eq 1 ] || fail "bench --scaling $bad: exit $rc, $(wc -l <stderr) lines: $(cat stderr)"
done
[ ! -e bad_scaling/scaling.csv ] || fail "a refused --scaling run left bad_scaling/scaling.csv"

# The pre-integration section: one record per table size and build, finite and positive.
if ! "$volscope" bench --section preintegration --frames 2 --entries 16,32,48 --output pre_out >stdout 2>stderr; then
  fail "bench --section preintegration failed: $(cat stderr)"
else
  n=$(grep -c '"section": *"preintegration"' pre_out/preintegration.jsonl)
  [ "$n" -eq 9 ] || fail "preintegration.jsonl has $n records, not 9 (3 sizes x 3 builds)"
  /usr/bin/python3 "$source_dir/scripts/bench_report.py" pre_out/preintegration.jsonl >/dev/null 2>page.err ||
    fail "bench_report.py refused preintegration.jsonl: $(cat page.err)"
fi
"$volscope" bench --section nonsense >stdout 2>stderr
rc=$?
[ $rc -eq 2 ] && [ "$(wc -l <stderr)" -eq 1 ] || fail "bench --section nonsense: exit $rc, $(cat stderr)"

# Bad options: exit 2 with one line.
# (CLI11's own parse errors add a "Run with --help" line, so only volscope's checks are held to one line.)
expect_usage() {
  "$volscope" bench --output bad "$@" >stdout 2>stderr
  local rc=$?
  if [ $rc -ne 2 ]; then fail "volscope bench $* exited $rc, wanted 2: $(cat stderr)"; return; fi
  if [ "$1" != --no-such-option ] && [ "$(wc -l <stderr)" -ne 1 ]; then
    fail "volscope bench $* printed $(wc -l <stderr) lines: $(cat stderr)"
  fi
}
expect_usage --scenes no-such-scene
expect_usage --renderers no-such-renderer
expect_usage --size 0
expect_usage --reference-step -1
expect_usage --gl vulkan
expect_usage --no-such-option
[ ! -e bad/results.csv ] || fail "a failed run left bad/results.csv"

if [ $failed -ne 0 ]; then echo "$failed failures"; exit 1; fi
echo "bench_test: all passed"
