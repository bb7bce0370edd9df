#!/usr/bin/env bash
# Set up everything on a fresh machine: a virtualenv in .venv with the Python dependencies and
# the Rust extension built in release mode (maturin). Re-running only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip "maturin>=1.5,<2"
VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH" \
    .venv/bin/maturin develop --release --extras dev --quiet 2>&1 | grep -vE '^(📦|✏️|🛠|🔗|🐍|⚠️  Warning: Failed to set|    Finished|   Compiling)' || true
.venv/bin/python -c "import tissue" || { echo "setup failed: tissue does not import" >&2; exit 1; }
