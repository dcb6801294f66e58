#!/usr/bin/env bash
# Runs each wire fuzz target (the codec; the sequence and run rules; the authenticated frame) for SECONDS (default 60) from the corpus kept in the repo.
# cargo-fuzz drives libFuzzer; on a stable toolchain RUSTC_BOOTSTRAP=1 lets it pass its flags, and
# --sanitizer none keeps it to coverage-guided fuzzing (the codec has no unsafe code to sanitise).
# New inputs go to a scratch directory; copy interesting ones into corpus/ by hand (after `cargo fuzz cmin`).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET=${1:-60}
# cargo-fuzz only drives cargo (which builds the fuzzers, optimised): a debug build of the tool
# itself is enough, and skips optimising it on a machine that has none.
command -v cargo-fuzz >/dev/null || cargo install --locked --debug cargo-fuzz
SCRATCH=$(mktemp -d)
for t in decode decode_sealed gate auth; do
    mkdir -p "$SCRATCH/$t"
    RUSTC_BOOTSTRAP=1 cargo fuzz run --sanitizer none "$t" "$SCRATCH/$t" "fuzz/corpus/$t" -- \
        -max_total_time="$SECONDS_PER_TARGET" -max_len=600
done
echo "fuzzing done, no crash; new inputs in $SCRATCH"
