#!/usr/bin/env bash
# Runs every fuzz target for a bounded time (seconds per target, default 30) against the corpus
# kept in the repo: the scenario-file reader (fuzz/corpus/), the wire decoder and the sequence and
# run rules (crates/tlsmc-wire/fuzz/corpus/), and the controller loop's state machine
# (fuzz/loop, corpus fuzz/corpus/loop_state), and the URDF reader with the arm it builds (fuzz/urdf,
# corpus fuzz/corpus/urdf). New inputs go to a scratch folder, so a CI run leaves the tree as it was;
# a crash fails the run and leaves its input in the scratch folder (printed by libFuzzer).
#
# The three cargo-fuzz workspaces are built first, one after the other (cargo locks a target
# folder, so they could not build side by side anyway), then the seven fuzzers run as jobs, as
# many at a time as there are cores (FUZZ_JOBS): each is one libFuzzer process on one core, so
# each still gets its whole time and its corpus, and the stage takes a half of it on 2 cores.
#
# `fuzz/run.sh build` only builds (.ci/run starts it at the lowest priority, SCHED_IDLE, beside
# the rest of CI, so the builds take the cores the rest leaves idle); `fuzz/run.sh [SECONDS]`
# builds what is not built yet and fuzzes.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_ONLY=false
if [ "${1:-}" = build ]; then
    BUILD_ONLY=true
    shift
fi
SECONDS_PER_TARGET=${1:-30}
JOBS=${FUZZ_JOBS:-$(nproc)}
PY=${PYTHON:-python3}
scratch=$(mktemp -d)
# Both cargo-fuzz workspaces (the wire's and the loop's) build into one target folder, so what they
# share (libFuzzer's C++ in libfuzzer-sys, tlsmc-wire) is compiled once, and a later run in
# the same clone compiles nothing.
export CARGO_TARGET_DIR="$PWD/target/fuzz"
SECONDS=0

# cargo-fuzz only drives cargo (which builds the fuzzers, optimised): a debug build of the tool
# itself is enough, and skips optimising it on a machine that has none.
command -v cargo-fuzz >/dev/null || cargo install --locked --debug cargo-fuzz
for dir in crates/tlsmc-wire/fuzz fuzz/loop fuzz/urdf; do
    echo "== fuzz: building $dir (cargo-fuzz, --sanitizer none)  (${SECONDS} s so far)"
    if ! RUSTC_BOOTSTRAP=1 cargo fuzz build --fuzz-dir "$dir" --sanitizer none >"$scratch/build.log" 2>&1; then
        tail -n 40 "$scratch/build.log"
        echo "building the fuzzers of $dir failed"
        exit 1
    fi
done
if $BUILD_ONLY; then
    echo "== fuzz: built in ${SECONDS} s"
    exit 0
fi
"$PY" -m pip install --quiet --disable-pip-version-check "atheris>=2.3"
bin="$CARGO_TARGET_DIR/$(rustc -vV | sed -n 's/^host: //p')/release"

# name, then the command; libFuzzer's own flags follow. New inputs go to $scratch/NAME, crashes to
# $scratch/artifacts/NAME/.
fuzzers=(
    "scenario_toml|$PY fuzz/python/fuzz_scenario_toml.py|fuzz/corpus/scenario_toml|-rss_limit_mb=2048"
    "decode|$bin/decode|crates/tlsmc-wire/fuzz/corpus/decode|-max_len=600"
    "decode_sealed|$bin/decode_sealed|crates/tlsmc-wire/fuzz/corpus/decode_sealed|-max_len=600"
    "gate|$bin/gate|crates/tlsmc-wire/fuzz/corpus/gate|-max_len=600"
    "auth|$bin/auth|crates/tlsmc-wire/fuzz/corpus/auth|-max_len=600"
    "loop_state|$bin/loop_state|fuzz/corpus/loop_state|-max_len=2000"
    "urdf|$bin/urdf|fuzz/corpus/urdf|-max_len=16384 -timeout=10"
)
echo "== fuzz: ${#fuzzers[@]} targets, ${SECONDS_PER_TARGET} s each, ${JOBS} at a time  (${SECONDS} s so far)"
declare -A names=()
failed=()
reap() {
    local pid status=0
    wait -n -p pid "${!names[@]}" || status=$?
    local name=${names[$pid]}
    unset "names[$pid]"
    if [ "$status" -ne 0 ]; then
        tail -n 40 "$scratch/$name.log"
        echo "fuzz target $name failed (exit $status; full log: $scratch/$name.log)"
        failed+=("$name")
    else
        echo "$name: $(grep -E '^Done [0-9]+ runs' "$scratch/$name.log")"
    fi
}
for f in "${fuzzers[@]}"; do
    IFS='|' read -r name cmd corpus flags <<<"$f"
    [ "${#names[@]}" -lt "$JOBS" ] || reap
    mkdir -p "$scratch/$name" "$scratch/artifacts/$name"
    # shellcheck disable=SC2086 # cmd and flags are word lists
    $cmd "$scratch/$name" "$corpus" -max_total_time="$SECONDS_PER_TARGET" $flags \
        -artifact_prefix="$scratch/artifacts/$name/" >"$scratch/$name.log" 2>&1 &
    names[$!]=$name
done
while [ "${#names[@]}" -gt 0 ]; do
    reap
done
if [ "${#failed[@]}" -gt 0 ]; then
    echo "fuzzing failed: ${failed[*]}"
    exit 1
fi
echo "== fuzz: all ${#fuzzers[@]} targets passed in ${SECONDS} s; new inputs in $scratch"
