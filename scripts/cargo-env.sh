# Sourced by scripts/setup.sh and scripts/test.sh: the environment maturin gives cargo when it
# builds the extension, also given to cargo clippy and cargo test. The build script of pyo3
# reruns when one of these differs, and pyo3, numpy and the extension crate are then rebuilt
# (46 s) by the next `maturin develop`, though no source changed.
VIRTUAL_ENV="$PWD/.venv"
PATH="$PWD/.venv/bin:$PATH"
PYO3_PYTHON="$PWD/.venv/bin/python"
PYTHON_SYS_EXECUTABLE="$PYO3_PYTHON"
PYO3_ENVIRONMENT_SIGNATURE=$("$PYO3_PYTHON" -c "import struct, sys; v = sys.version_info; print('%s-%d.%d-%dbit' % (sys.implementation.name, v[0], v[1], struct.calcsize('P') * 8))")
PYO3_BUILD_EXTENSION_MODULE=1
export VIRTUAL_ENV PATH PYO3_PYTHON PYTHON_SYS_EXECUTABLE PYO3_ENVIRONMENT_SIGNATURE PYO3_BUILD_EXTENSION_MODULE
