#!/usr/bin/env bash
# The one test command (README, .ci/run): every Rust test, then the package built and installed
# with its test extras into a virtual environment of its own (.venv, so nothing else installed on
# the machine interferes), then every Python test and the stub check. Works on a fresh clone.
# Passes however it is started, in a terminal or as a background job (`bash scripts/test.sh &`).
set -euo pipefail
cd "$(dirname "$0")/.."

# Each stage announces itself with its number, the wall time so far and the CPU time its commands
# have used so far (the machine may be shared: CPU time is the figure that load does not stretch).
SECONDS=0
scratch=$(mktemp -d)
# `times` runs in this shell (in a $(...) it would see only the subshell's children); its second line
# holds the children's user and system time, as "1m2.345s 0m0.678s".
cpu() {
    awk 'NR == 2 { t = 0; for (i = 1; i <= 2; i++) { split($i, a, "m"); t += a[1] * 60 + a[2] } printf "%d", t }' \
        "$scratch/times"
}
stage() {
    times >"$scratch/times"
    echo "== [$1/4] $2  (${SECONDS} s so far, $(cpu) s of CPU)"
}

VENV=${TLSMC_VENV:-.venv}
PY="$VENV/bin/python"
# The console script the tests call (`tlsmc`) is the one installed in stage 2.
export PATH="$PWD/$VENV/bin:$PATH"

# While cargo compiles (CPU-bound), the virtual environment and the third-party packages of the
# package and its dev extra are installed beside it (mostly unpacking pip's cache, I/O-bound);
# stage 2 then finds them installed and only builds and installs tlsmc itself.
(
    if [ ! -x "$PY" ]; then
        echo "== python3 -m venv $VENV"
        python3 -m venv "$VENV"
    fi
    "$PY" -m pip install --quiet --disable-pip-version-check --upgrade pip
    mapfile -t reqs < <("$PY" -c 'import tomllib
p = tomllib.load(open("pyproject.toml", "rb"))["project"]
print("\n".join(p["dependencies"] + p["optional-dependencies"]["dev"]))')
    "$PY" -m pip install --quiet --disable-pip-version-check "${reqs[@]}"
) >"$scratch/deps.log" 2>&1 &
deps=$!

stage 1 "cargo test --workspace: Rust unit, integration and doc tests (the README example among them)"
if ! cargo test --workspace --locked --no-run; then
    wait "$deps" || true
    exit 1
fi
if ! wait "$deps"; then
    cat "$scratch/deps.log"
    echo "installing the dev extra's dependencies into $VENV failed"
    exit 1
fi
cat "$scratch/deps.log"
# The wheel (stage 2: the extension's release build, in target/release, which cargo locks apart
# from the tests' target/debug) needs nothing the Rust tests' run makes, so it is built while they
# run, in the idle scheduling class (SCHED_IDLE): it takes only the CPU they leave unused (their
# real-time tests use a fraction of the cores, and preempt an idle-class task as soon as they
# wake). Its own process group, stopped with this script if it stops early.
idle=()
if command -v chrt >/dev/null && chrt --idle 0 true 2>/dev/null; then
    idle=(chrt --idle 0)
fi
setsid "${idle[@]}" "$PY" -m pip install --quiet --disable-pip-version-check ".[dev]" >"$scratch/wheel.log" 2>&1 &
wheel=$!
trap 'kill -- -"$wheel" 2>/dev/null || true' EXIT
cargo test --workspace --locked

stage 2 "pip install .[dev] into $VENV: the extension's release build by maturin, started beside the Rust tests' run"
if ! wait "$wheel"; then
    cat "$scratch/wheel.log"
    echo "pip install .[dev] into $VENV failed"
    exit 1
fi
trap - EXIT
cat "$scratch/wheel.log"
stage 3 "pytest (from tests/): the rest on pytest-xdist workers, then the real-time tests alone"
# From tests/, so the installed package, not the source tree, is what gets imported. The real-time
# tests (marker `realtime`, tests/conftest.py) run last, in one process with nothing beside them: a
# 1 kHz loop and its target need the cores a second worker would take.
(cd tests && "../$PY" -m pytest -q -p no:cacheprovider -n "${TLSMC_TEST_WORKERS:-2}" --dist loadgroup -m "not realtime")
(cd tests && "../$PY" -m pytest -q -p no:cacheprovider -p no:xdist -m realtime)
stage 4 "stubtest: the hand-written stubs against the extension"
"$PY" -m mypy.stubtest tlsmc._tlsmc
times >"$scratch/times"
echo "== all 4 stages passed in ${SECONDS} s, $(cpu) s of CPU"
