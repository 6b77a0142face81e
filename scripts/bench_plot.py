#!/usr/bin/python3
"""Error against time from `volscope bench`'s results.csv: one panel per scene, one colour per renderer, each
renderer's Pareto front (the variants no other variant of it beats in both time and error) as a line, peers as stars.

    /usr/bin/python3 scripts/bench_plot.py OUT/results.csv OUT/plot.png [--view az45]
    /usr/bin/python3 scripts/bench_plot.py --scaling OUT/scaling.csv OUT/scaling.png

--scaling: `volscope bench --scaling`'s costs on log-log axes, one panel per cost against the voxels (and the frame
costs against the pixels), one line per renderer labelled with its fitted exponent p (cost ~ n^p, least squares on
the logarithms, as the Markdown table gives it).

Needs Debian's python3-matplotlib. Only the rows of one view are drawn (default: the view the knob sweeps ran on,
else every row); an RMSE of 0 (an image identical to the reference) is drawn at the axis floor.
"""
import argparse
import csv
import math
import os

import matplotlib

matplotlib.use("Agg")  # no display: write the file only
import matplotlib.pyplot as plt  # noqa: E402

from bench_report import fitted_exponent  # noqa: E402  (scripts/bench_report.py: the page's tables fit the same)


def pareto(points):
    """The points no other point beats in both coordinates (time, error), fastest first."""
    front, best = [], math.inf
    for t, e, label in sorted(points):
        if e < best:
            front.append((t, e, label))
            best = e
    return front


SCALING_COSTS = [("read_ms", "read (ms)"), ("preprocess_ms", "preprocessing (ms)"),
                 ("first_frame_ms", "first frame (ms)"), ("steady_ms", "steady frame (ms)"),
                 ("tf_edit_ms", "TF edit +20 HU (ms)"), ("camera_move_ms", "camera move +5 deg (ms)"),
                 ("peak_rss_mib", "peak RSS (MiB)")]


def scaling_plot(csv_path, png):
    with open(csv_path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "ok"]
    if not rows:
        raise SystemExit("bench_plot.py: %s has no measured cells" % csv_path)
    renderers = list(dict.fromkeys(r["renderer"] for r in rows))
    colours = {name: plt.cm.tab10(i % 10) for i, name in enumerate(renderers)}
    panels = [("voxels", c, t) for c, t in SCALING_COSTS] + [("pixels", "steady_ms", "steady frame (ms)"),
                                                              ("pixels", "first_frame_ms", "first frame (ms)")]
    panels = [p for p in panels if any(r["sweep"] == p[0] for r in rows)]
    columns = 3
    lines = math.ceil(len(panels) / columns)
    fig, axes = plt.subplots(lines, columns, figsize=(5.2 * columns, 4.0 * lines), squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax, (sweep, column, title) in zip(axes.flat, panels):
        for name in renderers:
            mine = [r for r in rows if r["sweep"] == sweep and r["renderer"] == name and float(r[column]) > 0]
            points = sorted((float(r[sweep]), float(r[column])) for r in mine)
            if not points:
                continue
            p = fitted_exponent(points)
            label = name if p is None else "%s  p=%.2f" % (name, p)
            ax.plot([x for x, _ in points], [y for _, y in points], marker="*" if name.startswith("vtk") else "o",
                    color=colours[name], label=label, markersize=5, linewidth=1.2)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(title + (" vs voxels" if sweep == "voxels" else " vs pixels (fixed volume)"), fontsize=9)
        ax.set_xlabel(sweep)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    fig.suptitle("volscope bench --scaling: cost ~ n^p (p fitted per renderer)", fontsize=10)
    fig.tight_layout()
    part = png + ".part.png"
    fig.savefig(part, dpi=100)
    os.replace(part, png)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv")
    parser.add_argument("png")
    parser.add_argument("--view", default="az45")
    parser.add_argument("--scaling", action="store_true", help="the scaling benchmark's scaling.csv")
    args = parser.parse_args()
    if args.scaling:
        scaling_plot(args.csv, args.png)
        return
    with open(args.csv, newline="") as f:
        rows = [r for r in csv.DictReader(f)]
    if any(r["view"] == args.view for r in rows):
        rows = [r for r in rows if r["view"] == args.view]
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    if not scenes:
        raise SystemExit("bench_plot.py: %s has no rows" % args.csv)
    renderers = list(dict.fromkeys(r["renderer"] for r in rows))
    colours = {name: plt.cm.tab10(i % 10) for i, name in enumerate(renderers)}
    positive = [float(r["rmse"]) for r in rows if float(r["rmse"]) > 0]
    floor = min(positive) / 3 if positive else 1e-6

    columns = min(len(scenes), 3)
    lines = math.ceil(len(scenes) / columns)
    fig, axes = plt.subplots(lines, columns, figsize=(5.2 * columns, 4.2 * lines), squeeze=False)
    for ax in axes.flat[len(scenes):]:
        ax.set_visible(False)
    for ax, scene in zip(axes.flat, scenes):
        for name in renderers:
            mine = [r for r in rows if r["scene"] == scene and r["renderer"] == name]
            if not mine:
                continue
            points = [(float(r["median_ms"]), max(float(r["rmse"]), floor), r["settings"]) for r in mine]
            peer = mine[0]["peer"] == "1"
            mode = mine[0].get("mode", "composite")  # results.csv of older runs has no mode column
            label = name if mode == "composite" else "%s (%s mode, x-ray TF)" % (name, mode)
            ax.scatter([p[0] for p in points], [p[1] for p in points], color=colours[name],
                       marker="*" if peer else "o", s=90 if peer else 22, label=label, zorder=3)
            if not peer and len(points) > 1:
                front = pareto(points)
                ax.step([p[0] for p in front], [p[1] for p in front], where="post", color=colours[name],
                        linewidth=1.2, alpha=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(scene)
        ax.set_xlabel("median frame time (ms)")
        ax.set_ylabel("RMSE against the reference")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("volscope bench: error against time (%s view; lines: each renderer's Pareto front)" % args.view,
                 fontsize=10)
    fig.tight_layout()
    part = args.png + ".part.png"  # written whole, then moved into place
    fig.savefig(part, dpi=110)
    os.replace(part, args.png)


if __name__ == "__main__":
    main()
