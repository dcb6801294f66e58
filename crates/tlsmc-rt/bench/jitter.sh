#!/usr/bin/env bash
# Jitter benchmark (not a test): the release tlsmc-rt loop against tlsmc-target on loopback UDP
# (LINK=udp, default) or on a pseudo-terminal the target creates (LINK=serial) for DURATION s
# (default 60) with CONTROLLER (default proposed); prints the machine, the load and the loop's and
# target's timing figures.
# Usage: [LINK=serial] crates/tlsmc-rt/bench/jitter.sh [DURATION] [CONTROLLER] [extra tlsmc-rt flags]
set -euo pipefail
cd "$(dirname "$0")/../../.."
DURATION=${1:-60}
CONTROLLER=${2:-proposed}
shift $(( $# > 2 ? 2 : $# )) || true
cargo build --release -q -p tlsmc-rt
BIN=${CARGO_TARGET_DIR:-target}/release
OUT=$(mktemp -d)
port() { python3 -c 'import socket; s=socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
if [ "${LINK:-udp}" = serial ]; then
    "$BIN/tlsmc-target" --serial pty >"$OUT/target.json" 2>"$OUT/target.err" &
    TPID=$!
    sleep 0.3
    LINKARGS=(--serial "$(sed -n 's/^serial-pty: //p' "$OUT/target.err")")
else
    TP=$(port); LP=$(port)
    "$BIN/tlsmc-target" --udp 127.0.0.1:$TP --peer 127.0.0.1:$LP >"$OUT/target.json" 2>"$OUT/target.err" &
    TPID=$!
    sleep 0.3
    LINKARGS=(--udp 127.0.0.1:$TP --bind 127.0.0.1:$LP)
fi
echo "date: $(date -u +%Y-%m-%dT%H:%MZ)  nproc: $(nproc)  uname -r: $(uname -r)  load before: $(cut -d' ' -f1-3 /proc/loadavg)"
"$BIN/tlsmc-rt" "${LINKARGS[@]}" --controller "$CONTROLLER" --duration "$DURATION" \
    --log "$OUT/samples.csv" --report "$OUT/loop.json" "$@" >/dev/null 2>"$OUT/loop.err" || true
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
kill -TERM $TPID; wait $TPID || true
cat "$OUT/loop.err" "$OUT/target.err" >&2
python3 - "$OUT" <<'PY'
import json, sys
d = sys.argv[1]
l = json.load(open(f"{d}/loop.json")); t = json.load(open(f"{d}/target.json"))
f = lambda h: " ".join(f"{k} {h[k]}" for k in ("p50", "p99", "p99_9", "max"))
print(f"loop  {l['controller']} {l['link']}  realtime: {l['realtime']}")
print(f"  cycles {l['cycles']}  steps {l['steps']}  missed deadlines {l['missed_deadlines']}  skipped {l['skipped_cycles']}  cycles without state {l['cycles_without_state']}")
print(f"  period jitter us: {f(l['period_jitter_us'])}")
print(f"  wake latency us:  {f(l['wake_late_us'])}")
print(f"  round trip us:    {f(l['round_trip_us'])}")
print(f"  states lost {l['states_lost']}  dropped {l['dropped']['total']}  watchdog trips seen {l['watchdog_trips']}  allocations in loop {l['allocations_in_loop']}  log rows {l['log']}")
print(f"  tracking 5-8 s: MA {l['tracking']['ma_deg']} RMS {l['tracking']['rms_deg']} deg")
print(f"target  ticks {t['ticks']}  late ticks {t['late_ticks']}  watchdog trips {t['watchdog_trips']}  dropped {t['dropped']['total']}")
print(f"  tick lateness us: {f(t['tick_late_us'])}")
print(f"  round trip us:    {f(t['round_trip_us'])}")
print(f"  state->command us: {f(t['response_us'])}")
print(f"files: {d}")
PY
