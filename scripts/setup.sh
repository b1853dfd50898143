#!/usr/bin/env bash
# Fresh-machine set-up, idempotent: a project-local virtualenv (.venv) with torch==2.13.0
# from PyPI, and the stable link .libtorch -> that torch, which .cargo/config.toml hands to
# torch-sys (LIBTORCH) and build.rs turns into an rpath. A second run takes seconds.
set -euo pipefail
cd "$(dirname "$0")/.."

py=${PYTHON:-python3}
if ! command -v "$py" >/dev/null 2>&1; then
  echo "setup: '$py' not found. Install Python 3.9+ with venv and pip (Debian: apt-get install python3 python3-venv python3-pip), or set PYTHON=/path/to/python3." >&2
  exit 1
fi
if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo not found. Install Rust with rustup (https://rustup.rs)." >&2
  exit 1
fi
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $("$py" --version)"
  "$py" -m venv .venv || { echo "setup: '$py -m venv' failed; install the venv module (Debian: python3-venv)." >&2; exit 1; }
fi
if ! .venv/bin/python -m pip --version >/dev/null 2>&1; then
  echo "setup: pip is missing in .venv; install pip for $py (Debian: python3-pip)." >&2
  exit 1
fi

stamp=".venv/.uavroute-$(sha256sum scripts/requirements.txt | cut -c1-16)"
if [ ! -f "$stamp" ]; then
  echo "setup: installing Python packages (torch 2.13.0 is ~4.7 GB with its CUDA wheels; about a minute)"
  .venv/bin/python -m pip install --disable-pip-version-check -q -r scripts/requirements.txt
  touch "$stamp"
fi

torch_dir=$(.venv/bin/python -c 'import os, torch; print(os.path.dirname(torch.__file__))')
ln -sfn "$torch_dir" .libtorch

# The Python module `uavroute` (PyO3 + maturin), rebuilt when its sources change.
py_stamp=".venv/.uavroute-py-$(cat Cargo.lock crates/uavroute-sim/Cargo.toml crates/uavroute-py/Cargo.toml \
  crates/uavroute-py/pyproject.toml $(find crates/uavroute-sim/src crates/uavroute-py/src crates/uavroute-py/python \
  -type f -name '*.rs' -o -type f -name '*.py' | sort) | sha256sum | cut -c1-16)"
if [ ! -f "$py_stamp" ] || ! .venv/bin/python -c 'import uavroute' >/dev/null 2>&1; then
  echo "setup: building the Python module uavroute (crates/uavroute-py)"
  scripts/build_python.sh
  rm -f .venv/.uavroute-py-*
  touch "$py_stamp"
fi
echo "setup: ok (libtorch at .libtorch -> $torch_dir; Python module uavroute in .venv)"
