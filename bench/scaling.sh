#!/usr/bin/env bash
# Time and peak memory against the number of poses, 10^3 to 10^7, for `pivotcal
# calibrate` (default options, process start to exit) and scikit-surgerycalibration
# (numpy.loadtxt + its pivot_calibration, timed inside Python), on CSVs written by
# `pivotcal simulate`. Writes docs/performance-scaling.csv and draws
# docs/performance-scaling.svg (log-log) with matplotlib (pip install matplotlib).
# Prints each n's peak memory against the 64 MiB target.
#
# Usage: bench/scaling.sh [MAX_POSES]    (BENCH_DIR keeps the generated files; the
# 10^7-pose CSV is 0.9 GB, and scikit-surgerycalibration needs several GB of memory on it)
set -euo pipefail
cd "$(dirname "$0")/.."
max=${1:-10000000}
work=${BENCH_DIR:-$(mktemp -d)}
mkdir -p "$work"

# PIVOTCAL=path/to/pivotcal measures another build (an older one, to compare).
bin=${PIVOTCAL:-target/release/pivotcal}
[ -n "${PIVOTCAL:-}" ] || cargo build --release -q -p pivotcal
for n in 1000 10000 100000 1000000 10000000; do
  [ "$n" -le "$max" ] || continue
  [ -f "$work/bench_$n.csv" ] || "$bin" simulate --poses "$n" --seed 42 --out "$work/bench_$n.csv"
done
python3 bench/scaling.py "$bin" "$work" "$max" docs/performance-scaling.csv
python3 bench/plot_scaling.py docs/performance-scaling.csv docs/performance-scaling.svg
