#!/usr/bin/env bash
# Runs every fuzz target for a bounded time (seconds per target, default 30) against the corpus
# kept in the repo: the scenario-file reader (fuzz/corpus/), the wire decoder and the sequence and
# run rules (crates/tlsmc-wire/fuzz/corpus/), and the controller loop's state machine
# (fuzz/loop, corpus fuzz/corpus/loop_state), and the URDF reader with the arm it builds (fuzz/urdf,
# corpus fuzz/corpus/urdf). New inputs go to a scratch folder, so a CI run leaves the tree as it was;
# a crash fails the run and leaves its input in the scratch folder (printed by libFuzzer).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET=${1:-30}
PY=${PYTHON:-python3}
scratch=$(mktemp -d)
# Both cargo-fuzz workspaces (the wire's and the loop's) build into one target folder, so what they
# share (libFuzzer's C++ in libfuzzer-sys, tlsmc-wire) is compiled once, and a later run in
# the same clone compiles nothing.
export CARGO_TARGET_DIR="$PWD/target/fuzz"

echo "== fuzz: scenario-file reader (atheris), ${SECONDS_PER_TARGET} s"
"$PY" -m pip install --quiet --disable-pip-version-check "atheris>=2.3"
mkdir -p "$scratch/scenario_toml"
"$PY" fuzz/python/fuzz_scenario_toml.py "$scratch/scenario_toml" fuzz/corpus/scenario_toml \
    -max_total_time="$SECONDS_PER_TARGET" -rss_limit_mb=2048 -print_final_stats=1 2>&1 | tail -n 12

echo "== fuzz: wire-frame decoder (cargo-fuzz), ${SECONDS_PER_TARGET} s per target"
if ! bash crates/tlsmc-wire/fuzz/run.sh "$SECONDS_PER_TARGET" >"$scratch/wire.log" 2>&1; then
    tail -n 40 "$scratch/wire.log"
    echo "wire-decoder fuzzing failed (full log: $scratch/wire.log)"
    exit 1
fi
grep -E "^Done [0-9]+ runs|fuzzing done" "$scratch/wire.log"

echo "== fuzz: the loop's state machine (cargo-fuzz), ${SECONDS_PER_TARGET} s"
mkdir -p "$scratch/loop_state"
if ! RUSTC_BOOTSTRAP=1 cargo fuzz run --fuzz-dir fuzz/loop --sanitizer none loop_state "$scratch/loop_state" \
    fuzz/corpus/loop_state -- -max_total_time="$SECONDS_PER_TARGET" -max_len=2000 >"$scratch/loop.log" 2>&1; then
    tail -n 40 "$scratch/loop.log"
    echo "loop fuzzing failed (full log: $scratch/loop.log)"
    exit 1
fi
grep -E "^Done [0-9]+ runs" "$scratch/loop.log"

echo "== fuzz: the URDF reader and the arm it builds (cargo-fuzz), ${SECONDS_PER_TARGET} s"
mkdir -p "$scratch/urdf"
if ! RUSTC_BOOTSTRAP=1 cargo fuzz run --fuzz-dir fuzz/urdf --sanitizer none urdf "$scratch/urdf" \
    fuzz/corpus/urdf -- -max_total_time="$SECONDS_PER_TARGET" -max_len=16384 -timeout=10 >"$scratch/urdf.log" 2>&1; then
    tail -n 40 "$scratch/urdf.log"
    echo "URDF fuzzing failed (full log: $scratch/urdf.log)"
    exit 1
fi
grep -E "^Done [0-9]+ runs" "$scratch/urdf.log"
