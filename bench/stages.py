#!/usr/bin/env python3
"""Sorts a callgrind profile of `pivotcal calibrate` into the stages of a calibration
(docs/performance.md): instructions (self cost, inlined code included) by stage.

Usage: bench/stages.py POSES LABEL=callgrind.out [LABEL=callgrind.out ...]
(one column per profile, e.g. before=callgrind.out.1 after=callgrind.out.2)
"""
import re
import subprocess
import sys

# (stage, test on "source file:function") in order; the first match wins. Inlined code
# is attributed to its source file inside the function it was inlined into.
STAGES = [
    ("newline scan (memchr)", lambda f, fn: "memchr" in f or "memchr" in fn),
    # The digit loop (`digits`, lines.rs) is inlined into the record iterator beside the
    # line handling of the same file; lines.rs code there is counted as parsing, which
    # it mostly is (the newline scan itself is memchr's, above).
    ("number parsing", lambda f, fn: ("Records" in fn or "RowParser" in fn) and (
        f.endswith("fastrow.rs") or f.endswith("lines.rs") or "uint_macros" in f
        or "num/f64.rs" in f or "fast_float" in f)
        or any(k in fn for k in ("parse_f64", "RowLayout::cell", "fast_float"))),
    ("pose from the numbers (quaternion, checks)", lambda f, fn: ("Records" in fn or "RowParser" in fn)
        and (f.endswith("pose.rs") or "nalgebra" in f) or "from_quaternion" in fn),
    ("lines, fields, rows, records (reader plumbing)", lambda f, fn: any(
        k in fn for k in ("Records", "LineReader", "RowLayout", "RowParser", "table::split"))),
    ("accumulation (pass 1)", lambda f, fn: f.endswith("accumulator.rs") or "Accumulator" in fn
        or "Batch" in fn),
    ("honest uncertainty (block jackknife, pass 2)", lambda f, fn: f.endswith("jackknife.rs")
        or f.endswith("uncertainty.rs") or "TimeBlocks" in fn or "UncertaintyPass" in fn),
    ("robust check (noise model, histogram)", lambda f, fn: any(k in fn for k in (
        "AutoPass", "NoiseEstimator", "Moments", "BlockSums", "LogHistogram", "fast_ln"))
        or f.endswith("noise.rs") or f.endswith("robust.rs") or f.endswith("robust/auto.rs")),
    ("pass 2: decode, residual figures, tilt", lambda f, fn: "decode" in fn or "ResidualStats" in fn
        or "for_each_used_with_tilt" in fn or "TiltSpin" in fn
        or any(f.endswith(k) for k in ("figures.rs", "checks.rs", "run.rs", "tilt.rs"))),
    ("pass loops: spool write and read, dedupe (inlined)", lambda f, fn:
        "__rust_begin_short_backtrace" in fn or "pipeline::" in fn or f.endswith("pipeline.rs") or "encode" in fn
        or "BufWriter" in fn or "BufReader" in fn),
    ("memcpy, allocation", lambda f, fn: any(k in fn for k in ("memcpy", "memmove", "malloc", "free"))),
]


def stages(path):
    """Instructions by stage of one profile, and the total."""
    out = subprocess.run(["callgrind_annotate", "--inclusive=no", "--auto=no", "--threshold=100", path],
                         capture_output=True, text=True, check=True).stdout
    total = 0
    sums = {name: 0 for name, _ in STAGES}
    sums["other (start-up, solve, output)"] = 0
    for line in out.splitlines():
        m = re.match(r"^\s*([\d,]+) \([^)]*\)\s+(.*)$", line)
        if not m:
            continue
        count = int(m.group(1).replace(",", ""))
        where = m.group(2)
        if "PROGRAM TOTALS" in where:
            total = count
            continue
        where = re.sub(r"\s*\[[^\]]*\]$", "", where)
        f, _, fn = where.partition(":")
        for name, test in STAGES:
            if test(f, fn):
                sums[name] += count
                break
        else:
            sums["other (start-up, solve, output)"] += count
    return sums, total


def main():
    poses = int(sys.argv[1])
    runs = [arg.partition("=")[::2] for arg in sys.argv[2:]]
    results = [(label, *stages(path)) for label, path in runs]
    print("| stage | " + " | ".join(f"{label} (per pose)" for label, _, _ in results) + " |")
    print("| --- |" + " ---: |" * len(results))
    for name in results[0][1]:
        cells = [f"{sums[name] / poses:,.0f} ({100 * sums[name] / total:.0f}%)" for _, sums, total in results]
        print(f"| {name} | " + " | ".join(cells) + " |")
    print("| **total** | " + " | ".join(f"**{total / poses:,.0f}**" for _, _, total in results) + " |")


if __name__ == "__main__":
    main()
