#!/usr/bin/env python3
"""A small Table I of the seed paper (Lyons, Webster and Alterovitz 2009),
from Python: the paper's protocol (cannula.paper_scenes: the environments
`cannula generate paper` writes, fewer targets), planned by the paper's
method and by sqp (cannula.batch), tabulated per environment (time median,
mean, standard deviation; success; cost) and plotted to a PNG.

    PYTHONPATH=build/python /usr/bin/python3 docs/examples/table1.py -o table1.png

See docs/python.md.
"""

import argparse
import statistics
import time

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import cannula  # noqa: E402

METHODS = ("paper", "sqp")


def table(rows):
    """Per-scene statistics of batch rows: the paper's Table I columns."""
    out = {}
    for scene in dict.fromkeys(r["scene"] for r in rows):
        mine = [r for r in rows if r["scene"] == scene]
        times = [r["time_s"] for r in mine]
        costs = [r["cost"] for r in mine if r["status"] == "success"]
        out[scene] = {
            "targets": len(mine),
            "median": statistics.median(times),
            "mean": statistics.fmean(times),
            "sd": statistics.stdev(times) if len(times) > 1 else 0.0,
            "success": sum(r["status"] == "success" for r in mine) / len(mine),
            "cost": statistics.fmean(costs) if costs else float("nan"),
        }
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--environments", type=int, default=5)
    parser.add_argument("--targets", type=int, default=10, help="per environment")
    parser.add_argument("--threads", type=int, default=0, help="0: one per core")
    parser.add_argument("-o", "--output", default="table1.png", help="the figure (PNG)")
    args = parser.parse_args()

    scenes = [cannula.load_scene(doc, path=name + ".json")
              for name, doc in cannula.paper_scenes(args.seed, args.environments, args.targets)]
    results = {}
    for method in METHODS:
        started = time.monotonic()
        rows = cannula.batch(scenes, threads=args.threads, method=method)
        results[method] = table(rows)
        print(f"{method}: {len(rows)} targets in {time.monotonic() - started:.1f} s wall")

    names = [s.name for s in scenes]
    print()
    print("| env | method | median s | mean s | sd s | success | mean cost |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for scene in scenes:
        for method in METHODS:
            t = results[method][scene.file]
            print(f"| {scene.name} | {method} | {t['median']:.3f} | {t['mean']:.3f} | "
                  f"{t['sd']:.3f} | {100 * t['success']:.0f}% | {t['cost']:.4g} |")

    x = np.arange(len(names))
    width = 0.38
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    panels = [
        ("success", "valid plans (%)", lambda t: 100 * t["success"], None),
        ("time", "time per target (s, median; bar: sd)", lambda t: t["median"],
         lambda t: t["sd"]),
        ("cost", "mean cost of the valid plans", lambda t: t["cost"], None),
    ]
    for ax, (_, label, value, error) in zip(axes, panels):
        for k, method in enumerate(METHODS):
            ts = [results[method][s.file] for s in scenes]
            ax.bar(x + (k - 0.5) * width, [value(t) for t in ts], width, label=method,
                   yerr=[[0] * len(ts), [error(t) for t in ts]] if error else None,
                   capsize=3)
        ax.set_xticks(x, [n.replace("paper-", "(") + ")" for n in names])
        ax.set_xlabel("environment")
        ax.set_title(label, fontsize=10)
    axes[1].set_yscale("log")
    axes[0].set_ylim(0, 120)
    axes[0].set_yticks(range(0, 101, 20))
    axes[0].legend(loc="upper center", ncol=2)
    fig.suptitle(f"The paper's protocol, seed {args.seed}: {args.environments} environments "
                 f"x {args.targets} targets", fontsize=11)
    fig.savefig(args.output, dpi=120)
    print(f"\nfigure written to {args.output}")


if __name__ == "__main__":
    main()
