#!/usr/bin/python3
"""docs/BENCHMARKS.md's "Current figures" from the bench harness's records (src/bench/harness.h).

    scripts/bench_report.py RECORDS.jsonl... [--update docs/BENCHMARKS.md]

Reads every record (one JSON object a line, schema volscope-bench/1: records.jsonl of the sweeps, scaling.jsonl,
preintegration.jsonl, lighting.jsonl, distributed.jsonl) and prints the Markdown, or with --update puts it in place of the file's "## Current figures"
section (up to the next "## " heading: the decision log and what follows stay as they are). The output depends on
the records only (their order included), so that two runs of it on one run's records give the same page.
A malformed record is refused with one line naming the file, the line and the problem (exit 3); bad usage exits 2.
scripts/bench-report.sh runs the bench and then this.
"""
import argparse
import json
import math
import sys

SCHEMA = "volscope-bench/1"
HEADING = "## Current figures"
SECTIONS = {"sweep", "peer", "skip", "latency", "ratio", "scaling", "preintegration", "shearwarp-rounds", "profile",
            "lighting", "distributed", "message"}
# Key -> the types its value may have (None: JSON null).
KEYS = {"schema": (str,), "program": (str,), "section": (str,), "scene": (str,), "view": (str,),
        "renderer": (str,), "variant": (str,), "size": (str,), "mode": (str,), "frames": (int,),
        "median_ms": (int, float), "min_ms": (int, float), "figures": (dict,), "notes": (dict,), "commit": (str,),
        "machine": (str,), "date": (str,), "command": (str,)}
ERROR_KEYS = {"rmse": (int, float), "psnr": (int, float, type(None)), "ssim": (int, float), "max_abs": (int, float)}


class BadRecord(Exception):
    pass


def check(record, where):
    if not isinstance(record, dict):
        raise BadRecord("%s: not a JSON object" % where)
    if record.get("schema") != SCHEMA:
        raise BadRecord("%s: schema is %r, not %r" % (where, record.get("schema"), SCHEMA))
    for key, types in KEYS.items():
        if key not in record:
            raise BadRecord("%s: no %r" % (where, key))
        if not isinstance(record[key], types) or isinstance(record[key], bool):
            raise BadRecord("%s: %r is %r, not a %s" % (where, key, record[key], "/".join(t.__name__ for t in types)))
    for key, types in ERROR_KEYS.items():
        if key in record and (not isinstance(record[key], types) or isinstance(record[key], bool)):
            raise BadRecord("%s: %r is %r, not a number" % (where, key, record[key]))
    if record["section"] not in SECTIONS:
        raise BadRecord("%s: unknown section %r" % (where, record["section"]))
    for key in ("median_ms", "min_ms") + tuple(k for k in ("rmse", "ssim", "max_abs") if k in record):
        if not math.isfinite(record[key]) or record[key] < 0 and key != "ssim":
            raise BadRecord("%s: %r is %r" % (where, key, record[key]))


def read_records(paths):
    records = []
    for path in paths:
        try:
            lines = open(path, encoding="utf-8").read().splitlines()
        except OSError as e:
            raise BadRecord("%s: cannot read: %s" % (path, e.strerror))
        for n, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as e:
                raise BadRecord("%s:%d: not JSON (%s)" % (path, n, e.msg))
            check(record, "%s:%d" % (path, n))
            records.append(record)
    if not records:
        raise BadRecord("%s: no records" % ", ".join(paths))
    return records


def ms(v):
    if v >= 1000:
        return "%.2f s" % (v / 1000)
    return "%.1f" % v if v < 100 else "%.0f" % v


def g3(v):
    return "%.3g" % v


def psnr(r):
    return "inf" if r.get("psnr") is None else "%.1f" % r["psnr"]


def unique(items):
    return list(dict.fromkeys(items))


def table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out) + "\n"


def fitted_exponent(points):
    """Least-squares slope of log(cost) against log(size): p in cost ~ size^p (as bench_scaling.cpp fits it)."""
    logs = [(math.log(x), math.log(y)) for x, y in points if x > 0 and y > 0]
    if len(logs) < 2:
        return None
    mx = sum(x for x, _ in logs) / len(logs)
    my = sum(y for _, y in logs) / len(logs)
    sxx = sum((x - mx) ** 2 for x, _ in logs)
    return sum((x - mx) * (y - my) for x, y in logs) / sxx if sxx > 0 else None


def runs_part(records):
    runs = unique((r["program"], r["command"], r["commit"], r["date"], r["machine"]) for r in records)
    lines = ["Measured by (regenerate with `scripts/bench-report.sh`; absolute times are this machine's, compare "
             "figures of one run only):", ""]
    for program, command, commit, date, machine in runs:
        lines.append("- `%s` at commit `%s`, %s, on %s" % (command, commit, date, machine))
    messages = unique(r["notes"].get("text", "") for r in records if r["section"] == "message")
    for m in messages:
        lines.append("- Note: %s" % m)
    return "\n".join(lines) + "\n"


def sweep_part(records):
    rows = [r for r in records if r["section"] in ("sweep", "peer")]
    if not rows:
        return ""
    out = []
    for scene in unique(r["scene"] for r in rows):
        mine = [r for r in rows if r["scene"] == scene]
        views = unique(r["view"] for r in mine)
        # The sweep view: the one with the most variants (the others run each renderer's usual variant).
        sweep_view = max(views, key=lambda v: (sum(1 for r in mine if r["view"] == v), -views.index(v)))
        size = mine[0]["size"]
        out.append("### %s: time and error per renderer (view %s, %s)\n" % (scene, sweep_view, size))
        body = []
        for r in mine:
            if r["view"] != sweep_view:
                continue
            renderer = r["renderer"] + (" (peer)" if r["section"] == "peer" else "")
            if r["mode"] != "composite":
                renderer += " (%s)" % r["mode"]
            body.append([renderer, r["variant"], r["frames"], ms(r["median_ms"]), g3(r.get("rmse", 0)), psnr(r),
                         "%.4f" % r.get("ssim", 0)])
        out.append(table(["renderer", "variant", "frames", "median ms", "RMSE", "PSNR dB", "SSIM"], body))
        others = [v for v in views if v != sweep_view]
        if others:
            out.append("\nThe usual variant of each renderer on every view (median ms / RMSE):\n")
            keys = unique((r["renderer"], r["variant"]) for r in mine if r["view"] in others)
            body = []
            for renderer, variant in keys:
                cells = []
                for v in views:
                    hit = [r for r in mine if r["view"] == v and (r["renderer"], r["variant"]) == (renderer, variant)]
                    cells.append("%s / %s" % (ms(hit[0]["median_ms"]), g3(hit[0].get("rmse", 0))) if hit else "")
                body.append([renderer, variant] + cells)
            out.append(table(["renderer", "variant"] + views, body))
        out.append("")
    return "\n".join(out)


def skip_part(records):
    rows = [r for r in records if r["section"] == "skip" and r["figures"]]
    if not rows:
        return ""
    body = [[r["scene"], r["renderer"], r["variant"], ms(r["figures"]["on_ms"]), ms(r["figures"]["off_ms"]),
             "%.2fx" % r["figures"]["speed_up"], g3(r["figures"]["rmse_added"])] for r in rows]
    return ("### Skips (speed-up = time without / time with; RMSE added: with against without)\n\n" +
            table(["scene", "renderer", "skip", "ms with", "ms without", "speed-up", "RMSE added"], body) + "\n")


def ratio_part(records):
    rows = [r for r in records if r["section"] == "ratio"]
    if not rows:
        return ""
    body = []
    for r in rows:
        f = r["figures"]
        paired = "%.3f (%d rounds)" % (f["paired_ratio"], f.get("paired_rounds", f.get("rounds", 0))) \
            if "paired_ratio" in f else "not paired"
        body.append([r["scene"], r["notes"].get("peer", ""), ms(f.get("peer_ms", 0)), r["renderer"], r["variant"],
                     ms(r["median_ms"]), "%.3f" % f["ratio"] if "ratio" in f else "", paired])
    return ("### Peers at matched error (volscope / peer; each renderer's fastest variant with RMSE at most the "
            "peer's; < 1: volscope is faster; `paired` times the two in alternating rounds, the figure to quote)\n\n" +
            table(["scene", "peer", "peer ms", "renderer", "variant", "ms", "ratio", "paired"], body) + "\n")


SCALING_COSTS = [("read_ms", "read"), ("preprocess_ms", "preprocessing"), ("first_frame_ms", "first frame"),
                 ("steady_ms", "steady frame"), ("tf_edit_ms", "TF edit"), ("camera_move_ms", "camera move"),
                 ("peak_rss_mib", "peak RSS MiB")]


def scaling_part(records):
    rows = [r for r in records if r["section"] == "scaling"]
    if not rows:
        return ""
    out = ["### Scaling: costs against the volume and the image\n"]
    for sweep, title in (("voxels", "Against the volume"), ("pixels", "Against the image")):
        mine = [r for r in rows if r["variant"] == sweep]
        if not mine:
            continue
        body = []
        for r in mine:
            if r["notes"].get("status") != "ok":
                body.append([r["renderer"], r["scene"], r["size"]] + [""] * len(SCALING_COSTS) +
                            ["skipped: " + r["notes"].get("note", "")])
                continue
            f = r["figures"]
            body.append([r["renderer"], r["scene"], r["size"]] +
                        [("%.0f" % f[k]) if k == "peak_rss_mib" else ms(f[k]) for k, _ in SCALING_COSTS] + [""])
        out.append("%s (ms):\n" % title)
        out.append(table(["renderer", "volume", "image"] + [t for _, t in SCALING_COSTS] + ["note"], body))
        body = []
        for renderer in unique(r["renderer"] for r in mine):
            cells = []
            for key, _ in SCALING_COSTS:
                points = []
                for r in mine:
                    if r["renderer"] == renderer and r["notes"].get("status") == "ok":
                        w, h = (int(x) for x in r["size"].split("x"))
                        points.append((r["figures"]["voxels"] if sweep == "voxels" else w * h, r["figures"][key]))
                p = fitted_exponent(points)
                cells.append("-" if p is None else ("%.2f (%d)" % (p, len(points))).replace("-0.00 ", "0.00 "))
            body.append([renderer] + cells)
        out.append("\nFitted exponent p of cost ~ %s^p (least squares on log-log; in brackets the sizes):\n" % sweep)
        out.append(table(["renderer"] + [t for _, t in SCALING_COSTS], body) + "\n")
    return "\n".join(out)


def preintegration_part(records):
    rows = [r for r in records if r["section"] == "preintegration"]
    if not rows:
        return ""
    body = [[r["size"].split("x")[0], r["variant"], r["frames"], "%.3f" % r["median_ms"], "%.3f" % r["min_ms"]]
            for r in rows]
    return ("### Pre-integration table build (%s)\n\n" % rows[0]["scene"] +
            table(["entries", "build", "frames", "median ms", "min ms"], body) + "\n")


def other_part(records):
    rows = [r for r in records if r["section"] in ("shearwarp-rounds", "profile")]
    if not rows:
        return ""
    body = [[r["program"], r["scene"], r["view"], r["renderer"], r["variant"], r["notes"].get("stage", "frame"),
             r["frames"], "%.2f" % r["median_ms"]] for r in rows]
    return ("### Shear-warp programs (alternating rounds, profile)\n\n" +
            table(["program", "scene", "view", "renderer", "variant", "stage", "frames", "median ms"], body) + "\n")


def figures_cell(figures):
    return ", ".join("%s %s" % (k, g3(v)) for k, v in sorted(figures.items()))


def lighting_part(records):
    rows = [r for r in records if r["section"] == "lighting"]
    if not rows:
        return ""
    body = [[r["scene"], r["renderer"], r["variant"], r["size"], r["frames"], ms(r["median_ms"]),
             g3(r["rmse"]) if "rmse" in r else "", figures_cell(r["figures"])] for r in rows]
    return ("### Lighting: shadows and translucency (RMSE against the shadowed or translucent reference; cost rows: "
            "ratio = shadowed / unshadowed in alternating rounds)\n\n" +
            table(["scene", "renderer", "variant", "image", "frames", "median ms", "RMSE", "figures"], body) + "\n")


def distributed_part(records):
    rows = [r for r in records if r["section"] == "distributed"]
    if not rows:
        return ""
    body = [[r["scene"], r["renderer"], r["size"], "%d" % r["figures"].get("ranks", 0), ms(r["median_ms"]),
             ms(r["figures"].get("icet_composite_ms", 0)), ms(r["figures"].get("render_max_ms", 0)),
             ms(r["figures"].get("total_ms", 0)), "%.0f" % r["figures"].get("icet_bytes_sent_all", 0)] for r in rows]
    return ("### Distributed: volscope-mpi under mpirun (median over frames; composite on rank 0)\n\n" +
            table(["volume", "renderer", "image", "ranks", "composite ms", "IceT ms", "render ms (slowest)",
                   "total ms", "IceT bytes (all ranks)"], body) + "\n")


def report(records):
    parts = ["%s (generated)\n" % HEADING,
             "<!-- Generated by scripts/bench_report.py from the bench's records; do not edit: rerun "
             "scripts/bench-report.sh. -->\n",
             runs_part(records), sweep_part(records), skip_part(records), ratio_part(records), scaling_part(records),
             preintegration_part(records), lighting_part(records), distributed_part(records), other_part(records)]
    text = "\n".join(p for p in parts if p)
    while "\n\n\n" in text:
        text = text.replace("\n\n\n", "\n\n")
    return text.rstrip("\n") + "\n"


def update(path, text):
    lines = open(path, encoding="utf-8").read().split("\n")
    starts = [i for i, l in enumerate(lines) if l.startswith(HEADING)]
    if len(starts) != 1:
        raise BadRecord("%s: needs exactly one '%s' heading, has %d" % (path, HEADING, len(starts)))
    start = starts[0]
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    new = lines[:start] + text.rstrip("\n").split("\n") + [""] + lines[end:]
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(new))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("records", nargs="+")
    parser.add_argument("--update", metavar="BENCHMARKS_MD")
    args = parser.parse_args()
    try:
        text = report(read_records(args.records))
        if args.update:
            update(args.update, text)
        else:
            sys.stdout.write(text)
    except BadRecord as e:
        print("bench-report: %s" % e, file=sys.stderr)
        return 3  # a data error (src/core/error.h)
    return 0


if __name__ == "__main__":
    sys.exit(main())
