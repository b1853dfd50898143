#!/usr/bin/env bash
# Builds the Python module `uavroute` (crates/uavroute-py, PyO3) with maturin and
# installs it into .venv. Idempotent: cargo rebuilds only what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
rm -rf target/wheels/uavroute-*.whl
.venv/bin/maturin build --release --strip --quiet -m crates/uavroute-py/Cargo.toml \
  -i .venv/bin/python --out target/wheels
.venv/bin/python -m pip install --disable-pip-version-check -q --force-reinstall --no-deps \
  target/wheels/uavroute-*.whl
