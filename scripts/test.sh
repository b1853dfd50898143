#!/usr/bin/env bash
# Every test: set-up, Rust unit and integration tests, then the Python tests
# (TensorBoard event reader, TorchScript export through torch.jit.load).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo build --release --quiet
cargo test --release -- --test-threads 2
.venv/bin/python -m pytest -q scripts/tests
