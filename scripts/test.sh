#!/usr/bin/env bash
# The whole test suite from a fresh clone: set-up, the Rust habits (format, lints), the Rust
# core's tests, the extension's stub, the package metadata as an index would show it, the Python
# habits (ruff lint and format), then pytest.
# Extra arguments go to pytest (e.g. `bash scripts/test.sh -m slow`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# cargo in the environment maturin built the extension in, so that nothing here makes the next
# set-up rebuild it (scripts/cargo-env.sh); the core's test build reuses the extension's release
# artefacts of every dependency (the same features, rust/tissue-core/Cargo.toml).
source scripts/cargo-env.sh
cargo fmt --all --check
cargo clippy --release --all-targets --quiet -- -D warnings
cargo test -p tissue-core --release --quiet
# The hand-written stub of the extension must match it.
.venv/bin/python -m mypy.stubtest tissue._core
# The sdist's metadata (license, classifiers, README rendering), as PyPI would check it: seconds.
rm -rf target/sdist-check
.venv/bin/maturin sdist --out target/sdist-check > /dev/null 2>&1
.venv/bin/python -m twine check --strict target/sdist-check/*
# The Python side kept to the standard clippy keeps for Rust (rules in pyproject.toml, [tool.ruff]).
.venv/bin/ruff check python tests examples benchmarks
.venv/bin/ruff format --check python tests examples benchmarks
# One worker per core (pytest-xdist; an idle worker takes tests queued for the other);
# `bash scripts/test.sh -n 0` runs serially.
.venv/bin/python -m pytest -n auto --dist worksteal "$@"
