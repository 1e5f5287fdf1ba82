#!/usr/bin/env bash
# What `--report FILE.html` costs on a 1,000,000-pose CSV made by `pivotcal simulate`:
# `calibrate` without and with the report, RUNS runs of each taken in turns (so that a
# busy machine slows both alike), with the best and the median wall time of each, their
# ratios, the CPU time (user + system) ratio, and the page's size, also for a recording
# with 2% slips.
#
# Usage: bench/report_1m.sh [POSES] [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
poses=${1:-1000000}
runs=${2:-10}
work=${BENCH_DIR:-$(mktemp -d)}
csv="$work/bench_${poses}.csv"
slips="$work/bench_${poses}_slips.csv"

cargo build --release -q -p pivotcal
bin=target/release/pivotcal
[ -f "$csv" ] || "$bin" simulate --poses "$poses" --seed 42 --out "$csv" --truth "$work/truth.json"
[ -f "$slips" ] || "$bin" simulate --poses "$poses" --seed 43 --outliers 0.02 --out "$slips"
echo "file: $csv ($(du -h "$csv" | cut -f1), $poses poses), $(nproc) cores, $runs runs each"

: > "$work/times.txt"
for _ in $(seq "$runs"); do
  /usr/bin/time -f "plain %e %U %S" -a -o "$work/times.txt" "$bin" calibrate "$csv" --json > /dev/null 2>&1
  /usr/bin/time -f "report %e %U %S" -a -o "$work/times.txt" "$bin" calibrate "$csv" --json \
    --report "$work/report.html" > /dev/null 2>&1
done
python3 - "$work/times.txt" <<'PY'
import statistics, sys
runs = {"plain": [], "report": []}
for line in open(sys.argv[1]):
    kind, wall, user, system = line.split()
    runs[kind].append((float(wall), float(user) + float(system)))
best = {k: min(w for w, _ in v) for k, v in runs.items()}
median = {k: statistics.median(w for w, _ in v) for k, v in runs.items()}
cpu = {k: statistics.median(c for _, c in v) for k, v in runs.items()}
for k in runs:
    print(f"calibrate{' --report' if k == 'report' else ''}: best {best[k]:.3f} s, median {median[k]:.3f} s wall, median CPU {cpu[k]:.3f} s")
print(f"report overhead: {100 * (best['report'] / best['plain'] - 1):.1f}% (best), "
      f"{100 * (median['report'] / median['plain'] - 1):.1f}% (median), "
      f"{100 * (cpu['report'] / cpu['plain'] - 1):.1f}% (CPU)")
PY
echo "report size: $(stat -c %s "$work/report.html") bytes ($poses poses)"
"$bin" calibrate "$slips" --report "$work/report_slips.html" > /dev/null 2>&1 || true
echo "report size with 2% slips: $(stat -c %s "$work/report_slips.html") bytes"
