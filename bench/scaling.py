#!/usr/bin/env python3
"""The measurements of bench/scaling.sh: per n, pivotcal's median wall and CPU time and
peak RSS, and scikit-surgerycalibration's best time and peak RSS; written as CSV."""
import csv
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
from timing import interleaved, load, sksurgery  # noqa: E402


def main():
    binary, work, top, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    rows = []
    print(f"start: {load()}")
    for n in (1000, 10000, 100000, 1000000, 10000000):
        if n > top:
            continue
        path = f"{work}/bench_{n}.csv"
        runs = 21 if n <= 100000 else (7 if n <= 1000000 else 3)
        r = interleaved({"pivotcal": [binary, "calibrate", "--json", path]}, runs)["pivotcal"]
        sk = sksurgery(path, runs=3 if n <= 100000 else 1)
        row = {
            "poses": n,
            "bytes": os.path.getsize(path),
            "pivotcal_wall_s": round(r["wall"], 6),
            "pivotcal_cpu_s": round(r["cpu"], 6),
            "pivotcal_peak_mib": round(r["rss_kib"] / 1024, 1),
            "sksurgery_s": round(sk["wall"], 6) if sk else "",
            "sksurgery_cpu_s": round(sk["cpu"], 6) if sk else "",
            "sksurgery_peak_mib": round(sk["rss_kib"] / 1024, 1) if sk else "",
            "load_average": round(os.getloadavg()[0], 1),
            "cores": os.cpu_count(),
        }
        rows.append(row)
        # Written after every n, so that a long run stopped at 10^7 keeps the rest.
        with open(out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        ok = "met" if r["rss_kib"] <= 64 * 1024 else "NOT MET"
        sk_text = f"sksurgery {sk['wall']:.3f} s ({sk['wall'] / r['wall']:.0f}x), {sk['rss_kib'] / 1024:.0f} MiB" if sk else "sksurgery not installed"
        print(f"n={n:>8}: pivotcal {r['wall'] * 1e3:9.1f} ms wall {r['cpu'] * 1e3:9.1f} ms CPU, "
              f"peak {r['rss_kib'] / 1024:5.1f} MiB (<= 64 MiB: {ok}); {sk_text}; {load()}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
