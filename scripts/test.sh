#!/usr/bin/env bash
# Every test: set-up (which also builds the Python module), Rust unit and integration
# tests of the trainer and of the torch-free task crate, then the Python tests
# (TensorBoard event reader, TorchScript export, the Gymnasium envs and SB3 adapter).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo build --release --quiet
cargo test --release --workspace --exclude uavroute-py -- --test-threads 2
.venv/bin/python -m pytest -q scripts/tests
