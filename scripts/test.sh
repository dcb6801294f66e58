#!/usr/bin/env bash
# The one test command (README, .ci/run): installs the package with its test extras, then runs
# every Rust test and every Python test. Works on a fresh clone.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}

echo "== cargo test (workspace)"
cargo test --workspace --locked

if [ -f pyproject.toml ]; then
    echo "== pip install .[dev] (builds the extension with maturin)"
    "$PY" -m pip install --quiet --disable-pip-version-check ".[dev]"
    echo "== pytest"
    # Run from tests/ so the installed package, not the source tree, is what gets imported.
    (cd tests && "$PY" -m pytest -q -p no:cacheprovider)
    echo "== stubtest"
    "$PY" -m mypy.stubtest tlsmc._tlsmc
fi
