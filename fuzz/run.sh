#!/usr/bin/env bash
# Runs every fuzz target in turn for the seconds given, one job at a time (the machine
# is shared), then minimises each corpus. Needs a nightly toolchain and cargo-fuzz
# (`cargo install cargo-fuzz`). Crashes land in fuzz/artifacts/TARGET/; once fixed they
# are kept in fuzz/reproducers/TARGET/, which the stable tests replay.
#
# Usage: fuzz/run.sh [TARGET:SECONDS ...]   (default: every target, 1860 s in all)
set -uo pipefail
cd "$(dirname "$0")"
export TMPDIR=${TMPDIR:-/dev/shm}
specs=("$@")
[ ${#specs[@]} -gt 0 ] || specs=(table:240 detect:180 plus_mha:180 plus_nrrd:120 ndi:150
  motive:150 ros:100 jsonl:100 mat:180 matrix_dir:100 calfile_json:60 calfile_xml:60
  calfile_txt:60 calfile_tfm:60 igtl_header:60 igtl_body:100 igtl_stream:120 vrpn_wire:120)
for spec in "${specs[@]}"; do
  t=${spec%%:*}; s=${spec##*:}
  mkdir -p "artifacts/$t"
  cargo +nightly fuzz run -a -s none "$t" -- -max_total_time="$s" -jobs=1 -workers=1 \
    -timeout=10 -artifact_prefix="artifacts/$t/"
  echo "== $t: exit $?"
  tail -n 3 fuzz-0.log
done
for spec in "${specs[@]}"; do
  cargo +nightly fuzz cmin -a -s none "${spec%%:*}"
done
