#!/usr/bin/env bash
# Installs what the Python package's tests need (crates/pivotcal/tests/python.rs builds
# the wheel of crates/pivotcal-py into a virtual environment and runs its pytest suite):
# the venv module, maturin to build, numpy and pytest, and scikit-surgerycalibration to
# compare pivot_calibration with. Idempotent: a second run only checks.
set -euo pipefail

if ! python3 -c "import venv, ensurepip" 2>/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq python3-venv >/dev/null
fi

python3 -c "import maturin, numpy, pytest, sksurgerycalibration" 2>/dev/null ||
  python3 -m pip install --quiet --disable-pip-version-check maturin numpy pytest scikit-surgerycalibration

echo "python peers ready: $(python3 -m maturin --version 2>/dev/null || maturin --version), numpy $(python3 -c 'import numpy; print(numpy.__version__)'), pytest $(python3 -c 'import pytest; print(pytest.__version__)')"
