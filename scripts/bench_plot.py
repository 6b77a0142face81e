#!/usr/bin/python3
"""Error against time from `volscope bench`'s results.csv: one panel per scene, one colour per renderer, each
renderer's Pareto front (the variants no other variant of it beats in both time and error) as a line, peers as stars.

    /usr/bin/python3 scripts/bench_plot.py OUT/results.csv OUT/plot.png [--view az45]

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


def pareto(points):
    """The points no other point beats in both coordinates (time, error), fastest first."""
    front, best = [], math.inf
    for t, e, label in sorted(points):
        if e < best:
            front.append((t, e, label))
            best = e
    return front


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv")
    parser.add_argument("png")
    parser.add_argument("--view", default="az45")
    args = parser.parse_args()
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
