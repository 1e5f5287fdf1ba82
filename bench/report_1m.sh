#!/usr/bin/env bash
# What `--report FILE.html` costs on a 1,000,000-pose CSV made by `pivotcal simulate`:
# the best wall time of `calibrate` without and with the report over RUNS runs each,
# their ratio, the page's size, and the page's size for a recording with slips.
#
# Usage: bench/report_1m.sh [POSES] [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
poses=${1:-1000000}
runs=${2:-5}
work=${BENCH_DIR:-$(mktemp -d)}
csv="$work/bench_${poses}.csv"
slips="$work/bench_${poses}_slips.csv"

cargo build --release -q -p pivotcal
bin=target/release/pivotcal
[ -f "$csv" ] || "$bin" simulate --poses "$poses" --seed 42 --out "$csv" --truth "$work/truth.json"
[ -f "$slips" ] || "$bin" simulate --poses "$poses" --seed 43 --outliers 0.02 --out "$slips"
echo "file: $csv ($(du -h "$csv" | cut -f1), $poses poses), $(nproc) cores"

best() { # best wall time (s) of "$@" over $runs runs
  local b=""
  for _ in $(seq "$runs"); do
    local t0 t1 s
    t0=$(date +%s.%N)
    "$@" > /dev/null 2>&1
    t1=$(date +%s.%N)
    s=$(awk "BEGIN{print $t1 - $t0}")
    if [ -z "$b" ] || awk "BEGIN{exit !($s < $b)}"; then b=$s; fi
  done
  echo "$b"
}

# Alternate the two so that a busy machine slows both alike.
plain=$(best "$bin" calibrate "$csv" --json)
with=$(best "$bin" calibrate "$csv" --json --report "$work/report.html")
plain2=$(best "$bin" calibrate "$csv" --json)
with2=$(best "$bin" calibrate "$csv" --json --report "$work/report.html")
plain=$(awk "BEGIN{print ($plain < $plain2) ? $plain : $plain2}")
with=$(awk "BEGIN{print ($with < $with2) ? $with : $with2}")
echo "calibrate:               best ${plain} s"
echo "calibrate --report:      best ${with} s"
awk "BEGIN{printf \"report overhead: %.1f%%\n\", 100 * ($with / $plain - 1)}"
echo "report size: $(stat -c %s "$work/report.html") bytes ($poses poses)"
"$bin" calibrate "$slips" --report "$work/report_slips.html" > /dev/null 2>&1 || true
echo "report size with 2% slips: $(stat -c %s "$work/report_slips.html") bytes"
