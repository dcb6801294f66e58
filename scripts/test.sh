#!/usr/bin/env bash
# The one test command (README, .ci/run): every Rust test, then the package built and installed
# with its test extras into a virtual environment of its own (.venv, so nothing else installed on
# the machine interferes), then every Python test and the stub check. Works on a fresh clone.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo test (workspace)"
cargo test --workspace --locked

VENV=${TLSMC_VENV:-.venv}
if [ ! -x "$VENV/bin/python" ]; then
    echo "== python3 -m venv $VENV"
    python3 -m venv "$VENV"
fi
PY="$VENV/bin/python"
# The console script the tests call (`tlsmc`) is the one just installed.
export PATH="$PWD/$VENV/bin:$PATH"
echo "== pip install .[dev] into $VENV (builds the extension with maturin)"
"$PY" -m pip install --quiet --disable-pip-version-check --upgrade pip
"$PY" -m pip install --quiet --disable-pip-version-check ".[dev]"
echo "== pytest"
# From tests/, so the installed package, not the source tree, is what gets imported.
(cd tests && "../$PY" -m pytest -q -p no:cacheprovider)
echo "== stubtest"
"$PY" -m mypy.stubtest tlsmc._tlsmc
