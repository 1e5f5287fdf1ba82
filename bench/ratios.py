#!/usr/bin/env python3
"""The ratios of bench/ratios.sh (which makes the files and calls this)."""
import json
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(__file__))
from timing import interleaved, load, sksurgery  # noqa: E402


def verdict(ok):
    return "met" if ok else "NOT MET"


def main():
    binary, work, poses, runs = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    floor = sys.argv[5] if len(sys.argv) > 5 and sys.argv[5] else None
    csv = f"{work}/bench_{poses}.csv"
    txt = f"{work}/bench_{poses}.txt"
    mha = f"{work}/bench_{poses}.igs.mha"
    small = f"{work}/small_500.csv"
    size = {p: os.path.getsize(p) for p in (csv, txt, mha)}
    print(f"{poses} poses: CSV {size[csv] / 1e6:.0f} MB, whitespace table {size[txt] / 1e6:.0f} MB, "
          f"PLUS {size[mha] / 1e6:.0f} MB; {runs} interleaved runs each, medians")
    print(f"before: {load()}")
    cal = [binary, "calibrate", "--json"]
    cmds = {
        "auto": cal + [csv],
        "none": cal + [csv, "--robust", "none"],
        "wc": ["wc", "-l", csv],
        "txt": cal + [txt],
        "mha": cal + [mha],
    }
    if floor:
        cmds["floor"] = [floor, csv]
    else:
        print("the floor program is not measured: set FLOOR=path/to/parsefloor or FLOOR_SRC=its folder")
    r = interleaved(cmds, runs)
    print(f"after:  {load()}")
    for name, label in [("auto", "calibrate CSV (default: --robust auto)"),
                        ("none", "calibrate CSV --robust none"),
                        ("wc", "wc -l CSV"),
                        ("floor", "floor program (parse and sums only)"),
                        ("txt", "calibrate whitespace table"),
                        ("mha", "calibrate PLUS .igs.mha")]:
        if name not in r:
            continue
        v = r[name]
        print(f"  {label:40s} {v['wall'] * 1e3:8.1f} ms wall {v['cpu'] * 1e3:8.1f} ms CPU "
              f"peak RSS {v['rss_kib'] / 1024:6.1f} MiB")

    def ratio(a, b, key):
        return r[a][key] / r[b][key]

    sk = sksurgery(csv, runs=1)
    print("\nratio                                        wall     CPU   target")
    if sk:
        x, xc = sk["wall"] / r["auto"]["wall"], sk["cpu"] / r["auto"]["cpu"]
        print(f"  scikit-surgerycalibration / pivotcal   {x:8.1f}x {xc:7.1f}x  >= 30x  {verdict(x >= 30)}"
              f"   (sksurgery {sk['wall']:.2f} s wall {sk['cpu']:.2f} s CPU, peak {sk['rss_kib'] / 1024:.0f} MiB)")
    else:
        print("  scikit-surgerycalibration not installed (pip install scikit-surgerycalibration scipy)")
    for a, b, label, target in [("auto", "floor", "pivotcal / floor program", 1.5),
                                ("auto", "wc", "pivotcal / wc -l", None),
                                ("auto", "none", "--robust auto / --robust none", 1.1)]:
        if b not in r:
            print(f"  {label:38s}  not measured")
            continue
        w, c = ratio(a, b, "wall"), ratio(a, b, "cpu")
        if target is None:
            print(f"  {label:38s} {w:8.2f}x {c:7.2f}x  (for scale)")
        else:
            print(f"  {label:38s} {w:8.2f}x {c:7.2f}x  <= {target}x  {verdict(w <= target)}")
    per_byte = {k: r[k]["wall"] / size[p] for k, p in (("auto", csv), ("txt", txt), ("mha", mha))}
    per_byte_cpu = {k: r[k]["cpu"] / size[p] for k, p in (("auto", csv), ("txt", txt), ("mha", mha))}
    for k, label in (("txt", "whitespace table / CSV, per byte"), ("mha", "PLUS .igs.mha / CSV, per byte")):
        w, c = per_byte[k] / per_byte["auto"], per_byte_cpu[k] / per_byte_cpu["auto"]
        print(f"  {label:38s} {w:8.2f}x {c:7.2f}x  <= 1.5x  {verdict(w <= 1.5)}")

    # The small file, with the floor of starting any process on this machine now: `wc -l`
    # on the same file and `pivotcal --version` (start-up alone), interleaved.
    small_cmds = {
        "calibrate": cal + [small],
        "version": [binary, "--version"],
        "wc": ["wc", "-l", small],
    }
    if shutil.which("hyperfine"):
        subprocess.run(["hyperfine", "-N", "--warmup", "20", "--runs", "300", "--export-json",
                        f"{work}/small.json", *(" ".join(c) for c in small_cmds.values())],
                       capture_output=True, text=True, check=True)
        res = json.load(open(f"{work}/small.json"))["results"]
        small_r = {name: {"wall": x["median"], "cpu": x["user"] + x["system"], "min": x["min"]}
                   for name, x in zip(small_cmds, res)}
        how = "hyperfine -N, 300 runs, median wall, mean CPU"
    else:
        small_r = interleaved(small_cmds, 300, warmup=20)
        for v in small_r.values():
            v["min"] = min(v["walls"])
        how = "300 interleaved runs, medians (install hyperfine for a finer clock)"
    c = small_r["calibrate"]
    print(f"  500-pose recording, start to exit      {c['wall'] * 1e3:6.2f} ms wall {c['cpu'] * 1e3:5.2f} ms CPU"
          f"  < 5 ms  {verdict(c['wall'] < 5e-3)}  (fastest run {c['min'] * 1e3:.2f} ms)")
    print(f"      ({how}; on this machine now `wc -l` of it takes {small_r['wc']['wall'] * 1e3:.2f} ms wall"
          f" {small_r['wc']['cpu'] * 1e3:.2f} ms CPU, `pivotcal --version` {small_r['version']['wall'] * 1e3:.2f} ms wall"
          f" {small_r['version']['cpu'] * 1e3:.2f} ms CPU)")
    print(f"  peak memory at {poses} poses          {r['auto']['rss_kib'] / 1024:6.1f} MiB"
          f"  <= 64 MiB  {verdict(r['auto']['rss_kib'] <= 64 * 1024)}  (bench/scaling.sh: up to 10^7)")
    print(f"end: {load()}")


if __name__ == "__main__":
    main()
