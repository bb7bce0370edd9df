#!/usr/bin/env bash
# The whole test suite from a fresh clone: set-up, the Rust core's tests, then pytest.
# Extra arguments go to pytest (e.g. `bash scripts/test.sh -m slow`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo test -p tissue-core --release --quiet
# The hand-written stub of the extension must match it.
.venv/bin/python -m mypy.stubtest tissue._core
.venv/bin/python -m pytest "$@"
