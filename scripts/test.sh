#!/usr/bin/env bash
# The one test command (README, .ci/run): every Rust test, then the package built and installed
# with its test extras into a virtual environment of its own (.venv, so nothing else installed on
# the machine interferes), then every Python test and the stub check. Works on a fresh clone.
set -euo pipefail
cd "$(dirname "$0")/.."

# Each stage announces itself with its number and the time taken so far.
SECONDS=0
stage() { echo "== [$1/4] $2  (${SECONDS} s so far)"; }

stage 1 "cargo test --workspace: Rust unit, integration and doc tests (the README example among them)"
cargo test --workspace --locked

VENV=${TLSMC_VENV:-.venv}
if [ ! -x "$VENV/bin/python" ]; then
    echo "== python3 -m venv $VENV"
    python3 -m venv "$VENV"
fi
PY="$VENV/bin/python"
# The console script the tests call (`tlsmc`) is the one just installed.
export PATH="$PWD/$VENV/bin:$PATH"
stage 2 "pip install .[dev] into $VENV: compiles the extension with maturin (about a minute, silent)"
"$PY" -m pip install --quiet --disable-pip-version-check --upgrade pip
"$PY" -m pip install --quiet --disable-pip-version-check ".[dev]"
stage 3 "pytest (from tests/)"
# From tests/, so the installed package, not the source tree, is what gets imported.
(cd tests && "../$PY" -m pytest -q -p no:cacheprovider)
stage 4 "stubtest: the hand-written stubs against the extension"
"$PY" -m mypy.stubtest tlsmc._tlsmc
echo "== all 4 stages passed in ${SECONDS} s"
