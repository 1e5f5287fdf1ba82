#!/usr/bin/env bash
# Times `pivotcal calibrate` on a 1,000,000-pose CSV made by `pivotcal simulate`, records
# its peak memory with /usr/bin/time -v, and, where scikit-surgerycalibration is
# installed (pip install scikit-surgerycalibration), times its one-step method on the
# same file in the same run.
#
# Usage: bench/calibrate_1m.sh [POSES] [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
poses=${1:-1000000}
runs=${2:-5}
work=${BENCH_DIR:-$(mktemp -d)}
csv="$work/bench_${poses}.csv"

cargo build --release -q -p pivotcal
bin=target/release/pivotcal
[ -f "$csv" ] || "$bin" simulate --poses "$poses" --seed 42 --out "$csv" --truth "$work/truth.json"
echo "file: $csv ($(du -h "$csv" | cut -f1), $poses poses), $(nproc) cores"

best=""
for i in $(seq "$runs"); do
  /usr/bin/time -v "$bin" calibrate "$csv" --json > "$work/out.json" 2> "$work/time.txt"
  secs=$(awk -F': ' '/Elapsed \(wall clock\)/ {split($2,a,":"); print a[1]*60+a[2]}' "$work/time.txt")
  rss=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$work/time.txt")
  echo "pivotcal calibrate run $i: ${secs} s wall, peak RSS $((rss / 1024)) MiB"
  if [ -z "$best" ] || awk "BEGIN{exit !($secs < $best)}"; then best=$secs; fi
done
echo "pivotcal calibrate best of $runs: ${best} s (default: --robust auto)"
if command -v perf >/dev/null && perf stat -r 1 true >/dev/null 2>&1; then
  # Finer than /usr/bin/time's 10 ms: mean and spread over repeated runs.
  for robust in auto none; do
    perf stat -r "$runs" "$bin" calibrate "$csv" --json --robust "$robust" 2>&1 >/dev/null |
      awk -v r="$robust" '/time elapsed/ {print "perf stat, --robust " r ": " $1 " s +- " $3 " s over '"$runs"' runs"}'
  done
fi
python3 - "$work/out.json" "$work/truth.json" <<'PY'
import json, sys
out = json.load(open(sys.argv[1])); truth = json.load(open(sys.argv[2]))
err = sum((a - b) ** 2 for a, b in zip(out["tip"], truth["tip"])) ** 0.5
print(f"pivotcal tip error vs truth: {err:.5f} mm, rms_distance {out['rms_distance']:.4f} mm")
PY

if python3 -c "import sksurgerycalibration" 2>/dev/null; then
  python3 - "$csv" "$work/out.json" <<'PY'
import sys, time, json
import numpy as np
from scipy.spatial.transform import Rotation
from sksurgerycalibration.algorithms import pivot as p
t0 = time.perf_counter()
data = np.loadtxt(sys.argv[1], delimiter=",", skiprows=1)
t1 = time.perf_counter()
n = data.shape[0]
mats = np.zeros((n, 4, 4))
# Columns: time,x,y,z,qw,qx,qy,qz; scipy wants x,y,z,w.
mats[:, :3, :3] = Rotation.from_quat(data[:, [5, 6, 7, 4]]).as_matrix()
mats[:, :3, 3] = data[:, 1:4]
mats[:, 3, 3] = 1.0
t2 = time.perf_counter()
tip, pivot, rms = p.pivot_calibration(mats)
t3 = time.perf_counter()
ours = json.load(open(sys.argv[2]))
d = np.linalg.norm(np.ravel(tip) - np.array(ours["tip"]))
print(f"scikit-surgerycalibration: load {t1-t0:.3f} s, matrices {t2-t1:.3f} s, pivot_calibration {t3-t2:.3f} s, total {t3-t0:.3f} s")
print(f"scikit-surgerycalibration tip differs from pivotcal's by {d:.2e} mm (its rms {float(rms):.4f} = our rms_component {ours['rms_component']:.4f})")
PY
else
  echo "scikit-surgerycalibration not installed: pip install scikit-surgerycalibration to compare"
fi
