#!/usr/bin/env bash
# Issue 15: the 200 Hz control loop's jitter with the telemetry off, with run.mcap, and with
# run.mcap plus a live Foxglove viewer subscribed to every channel (tests/dev/foxglove_client.py),
# each `flockd sim config/sim.yaml --realtime` for SECONDS (default 20), ROUNDS times alternating
# (default 2). Prints the loop line each run ends with. Needs target/pyenv (tests/dev/pyenv.sh)
# and a release build (cargo build --release).
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${FLOCKD_BIN:-target/release/flockd}
S=${1:-20}; ROUNDS=${2:-2}
TMP=$(mktemp -d "${TMPDIR:-/tmp}/flockd-jitter-XXXXXX"); trap 'rm -rf "$TMP"' EXIT
for mcap in false true; do
  sed -e "s/duration_s: 30/duration_s: $S/" -e "s/mcap: true.*/mcap: $mcap/" config/sim.yaml >"$TMP/mcap-$mcap.yaml"
done
run() { # name config [viewer]
  local out=$TMP/$1.out
  "$BIN" sim "$2" --realtime --headless ${3:+--foxglove 127.0.0.1:0} --out "$TMP/run-$1" >"$out" 2>&1 &
  local pid=$!
  if [ -n "${3:-}" ]; then
    local addr=""
    for _ in $(seq 50); do addr=$(grep -ao "ws://[0-9.:]*" "$out" | head -1 | sed 's#ws://##' || true); [ -n "$addr" ] && break; sleep 0.1; done
    target/pyenv/bin/python tests/dev/foxglove_client.py "$addr" '*' $((S - 4)) | python3 -c "import json,sys; v=json.load(sys.stdin); print(f'  viewer: {v[\"messages\"]} messages, {v[\"rate_hz_wall\"]:.0f}/s')"
  fi
  wait $pid
  echo "$1: $(grep -a 'control loop:' "$out")"
}
for r in $(seq "$ROUNDS"); do
  run "off-$r" "$TMP/mcap-false.yaml"
  run "mcap-$r" "$TMP/mcap-true.yaml"
  run "mcap+viewer-$r" "$TMP/mcap-true.yaml" viewer
done
