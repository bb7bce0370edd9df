#!/usr/bin/env bash
# Set up everything on a fresh machine: a virtualenv in .venv with the Python dependencies and
# the Rust extension built in release mode (maturin). Re-running only rebuilds what changed.
# Quiet: what pip, cargo and maturin print goes to .venv/setup.log, and one line says what was
# done; `bash scripts/setup.sh -v` shows it all as it comes. A failure prints the log's end.
set -euo pipefail
cd "$(dirname "$0")/.."
verbose=0
for arg in "$@"; do
    case "$arg" in
        -v | --verbose) verbose=1 ;;
        *) echo "usage: bash scripts/setup.sh [-v]" >&2 && exit 2 ;;
    esac
done
start=$SECONDS
PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
log=.venv/setup.log
: >"$log"
# Run a command with its output in the log (and on the terminal with -v).
step() {
    if [ "$verbose" = 1 ]; then "$@" 2>&1 | tee -a "$log"; else "$@" >>"$log" 2>&1; fi
}
fail() {
    echo "setup failed: $1; the end of $log:" >&2
    tail -n 30 "$log" >&2
    exit 1
}
if ! .venv/bin/python -c "import maturin" 2>/dev/null; then
    step .venv/bin/python -m pip install --disable-pip-version-check --upgrade pip "maturin>=1.5,<2" ||
        fail "pip could not install maturin"
fi
# The environment maturin builds the extension in, which cargo in scripts/test.sh shares so
# that its builds do not invalidate this one (scripts/cargo-env.sh).
source scripts/cargo-env.sh
# The dependencies are installed again only when pyproject.toml changed (pip's check of them
# alone takes 10 s); otherwise maturin only builds the extension into python/tissue/.
stamp=.venv/.setup-pyproject.toml
install=()
if cmp -s pyproject.toml "$stamp" && .venv/bin/python -c "import tissue" 2>/dev/null; then
    install=(--skip-install)
fi
step .venv/bin/maturin develop --release --extras dev "${install[@]}" ||
    fail "maturin could not build or install the extension"
cp pyproject.toml "$stamp"
.venv/bin/python -c "import tissue" >>"$log" 2>&1 || fail "tissue does not import"
compiled=$(grep -c "^ *Compiling " "$log" || true)
built="extension up to date"
[ "$compiled" -gt 0 ] && built="extension built ($compiled crates compiled)"
version=$(.venv/bin/python -c "import tissue; print(tissue.__version__)")
echo "setup: tissue $version in .venv, $built, $((SECONDS - start)) s (log: $log)"
