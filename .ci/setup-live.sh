#!/usr/bin/env bash
# Installs the real peers of the live-source tests (pivotcal-live, `pivotcal record`,
# `calibrate --live`): Debian's OpenIGTLink library and examples, built against it,
# pyigtl from PyPI, and tmux (the terminal the live view's tests draw in). Idempotent: a
# second run only checks.
set -euo pipefail

EXAMPLES_SRC=/usr/share/doc/openigtlink-examples/examples
OUT=${PIVOTCAL_IGTL_EXAMPLES:-$HOME/.cache/pivotcal/igtl-examples}

need_apt=0
for pkg in libopenigtlink-dev openigtlink-examples cmake g++ make tmux; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need_apt=1
done
if [ "$need_apt" = 1 ]; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq libopenigtlink-dev openigtlink-examples cmake g++ make tmux >/dev/null
fi

python3 -c "import pyigtl, numpy" 2>/dev/null ||
  python3 -m pip install --quiet --disable-pip-version-check pyigtl numpy

# The examples ship as sources: build TrackerServer (TRANSFORM) and TrackingDataServer
# (TDATA after STT_TDATA), the servers pivotcal reads from, and ReceiveServer (prints
# every TRANSFORM it receives), the one `pivotcal send` writes to, against the installed
# library, outside the git tree.
mkdir -p "$OUT/bin"
for dir in Tracker TrackingData Receiver; do
  case $dir in
    Tracker) exe=TrackerServer ;;
    TrackingData) exe=TrackingDataServer ;;
    Receiver) exe=ReceiveServer ;;
  esac
  if [ -x "$OUT/bin/$exe" ]; then
    continue
  fi
  rm -rf "$OUT/build/$dir"
  mkdir -p "$OUT/build/$dir"
  cp -r "$EXAMPLES_SRC/$dir" "$OUT/build/$dir/src"
  cmake -S "$OUT/build/$dir/src" -B "$OUT/build/$dir/build" -DCMAKE_BUILD_TYPE=Release -Wno-dev -Wno-deprecated \
    >/dev/null
  cmake --build "$OUT/build/$dir/build" --target "$exe" -j 2 >/dev/null
  cp "$OUT/build/$dir/build/$exe" "$OUT/bin/$exe"
done
echo "live peers ready: $OUT/bin/TrackerServer, $OUT/bin/TrackingDataServer, $OUT/bin/ReceiveServer, pyigtl $(python3 -c 'import pyigtl; print(pyigtl.__version__)' 2>/dev/null || echo '?')"
