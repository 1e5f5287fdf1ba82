#!/usr/bin/env bash
# Installs what the report tests need: Debian's headless-capable Chromium, which renders
# the `calibrate --report` pages (DOM dump and screenshots), and a font for their text.
# Idempotent: a second run only checks.
set -euo pipefail

need_apt=0
for pkg in chromium fonts-dejavu-core; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need_apt=1
done
if [ "$need_apt" = 1 ]; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq chromium fonts-dejavu-core >/dev/null
fi
echo "report peer ready: $(chromium --version 2>/dev/null | head -1)"
