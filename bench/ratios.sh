#!/usr/bin/env bash
# The speed targets of docs/performance.md, each measured as a ratio in one run:
#
#   - default options against scikit-surgerycalibration (numpy.loadtxt + pivot_calibration)
#   - default options against the floor program (only parses; see below) and `wc -l`
#   - --robust auto against --robust none
#   - a whitespace table and a PLUS .igs.mha against the CSV, per byte
#   - a 500-pose recording end to end (process start to exit)
#   - peak memory (bench/scaling.sh measures it from 10^3 to 10^7 poses)
#
# Commands are run interleaved and their medians compared, so a load that comes and goes
# on a shared machine falls on all of them alike; the load average is printed with the
# results, and CPU-time ratios next to the wall-time ones.
#
# Usage: bench/ratios.sh [POSES] [RUNS]    (BENCH_DIR keeps the generated files)
#
# The floor is a separate small program (docs/performance.md describes it): it maps the
# file, parses every number with fast-float2 on two threads and accumulates the one-step
# sums, and checks nothing. FLOOR=path/to/parsefloor measures a built one;
# FLOOR_SRC=path/to/its/cargo/folder builds it first (into the bench folder, never into
# its own). Without either, the floor's ratio is skipped and said so.
set -euo pipefail
cd "$(dirname "$0")/.."
poses=${1:-1000000}
runs=${2:-9}
work=${BENCH_DIR:-$(mktemp -d)}
mkdir -p "$work"

# PIVOTCAL=path/to/pivotcal measures another build (an older one, to compare).
bin=${PIVOTCAL:-target/release/pivotcal}
[ -n "${PIVOTCAL:-}" ] || cargo build --release -q -p pivotcal
csv="$work/bench_${poses}.csv"
[ -f "$csv" ] || "$bin" simulate --poses "$poses" --seed 42 --out "$csv" --truth "$work/truth_${poses}.json"
[ -f "$work/bench_${poses}.igs.mha" ] ||
  python3 bench/layouts.py "$csv" "$work/bench_${poses}.txt" "$work/bench_${poses}.igs.mha"
[ -f "$work/small_500.csv" ] || "$bin" simulate --poses 500 --seed 7 --out "$work/small_500.csv"
floor=${FLOOR:-}
if [ -z "$floor" ] && [ -n "${FLOOR_SRC:-}" ]; then
  if [ -f "$FLOOR_SRC/Cargo.toml" ]; then
    CARGO_TARGET_DIR="$work/floor-target" cargo build --release -q --manifest-path "$FLOOR_SRC/Cargo.toml"
    floor="$work/floor-target/release/parsefloor"
  else
    echo "FLOOR_SRC=$FLOOR_SRC holds no Cargo.toml: the floor is not measured" >&2
  fi
fi
if [ -n "$floor" ] && [ ! -x "$floor" ]; then
  echo "FLOOR=$floor is not an executable: the floor is not measured" >&2
  floor=""
fi
python3 bench/ratios.py "$bin" "$work" "$poses" "$runs" "$floor"
