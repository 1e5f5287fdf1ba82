#!/usr/bin/env python3
"""Draws docs/performance-scaling.svg from the CSV of bench/scaling.py: time against the
number of poses on log-log axes, pivotcal and scikit-surgerycalibration.

Usage: bench/plot_scaling.py IN.csv OUT.svg [PREVIEW.png]
"""
import csv
import sys

import matplotlib

matplotlib.use("svg")
import matplotlib.pyplot as plt  # noqa: E402

matplotlib.rcParams["svg.hashsalt"] = "pivotcal"  # the same data draws the same file


def main():
    src, out = sys.argv[1], sys.argv[2]
    rows = list(csv.DictReader(open(src)))
    n = [int(r["poses"]) for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.loglog(n, [float(r["pivotcal_wall_s"]) for r in rows], "o-", label="pivotcal calibrate (wall, start to exit)")
    ax.loglog(n, [float(r["pivotcal_cpu_s"]) for r in rows], "o--", label="pivotcal calibrate (CPU, both threads)")
    sk = [(k, float(r["sksurgery_s"])) for k, r in zip(n, rows) if r["sksurgery_s"]]
    if sk:
        ax.loglog([k for k, _ in sk], [t for _, t in sk], "s-",
                  label="scikit-surgerycalibration (loadtxt + pivot_calibration, wall)")
        skc = [(k, float(r["sksurgery_cpu_s"])) for k, r in zip(n, rows) if r.get("sksurgery_cpu_s")]
        ax.loglog([k for k, _ in skc], [t for _, t in skc], "s--",
                  label="scikit-surgerycalibration (CPU, all threads)")
    ax.set_xlabel("poses in the CSV")
    ax.set_ylabel("time (s)")
    loads = [float(r["load_average"]) for r in rows if r.get("load_average")]
    where = f"{rows[0].get('cores', '?')} cores, load average {min(loads):.0f} to {max(loads):.0f}" if loads else ""
    ax.set_title(f"Pivot calibration of a CSV written by pivotcal simulate\n{where}", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, metadata={"Date": None})
    if len(sys.argv) > 3:
        fig.savefig(sys.argv[3], dpi=80)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
