#!/usr/bin/env bash
# Issue 15 item 3: the 200 Hz control loop's jitter without Zenoh and with a `zenoh:` section
# (listening on loopback, poses at 50 Hz, status at 5 Hz) and an eclipse-zenoh subscriber on `**`
# (tests/dev/zenoh_sub.py), each `flockd sim config/sim.yaml --realtime` for SECONDS (default 20),
# ROUNDS times alternating (default 2). Prints the loop line each run ends with. Needs a flockd
# built with `--features zenoh` (FLOCKD_BIN, default target/release/flockd) and
# `tests/dev/pyenv.sh zenoh`.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${FLOCKD_BIN:-target/release/flockd}
S=${1:-20}; ROUNDS=${2:-2}
TMP=$(mktemp -d "${TMPDIR:-/tmp}/flockd-zjitter-XXXXXX"); trap 'rm -rf "$TMP"' EXIT
PORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
sed -e "s/duration_s: 30/duration_s: $S/" config/sim.yaml >"$TMP/off.yaml"
{ cat "$TMP/off.yaml"; printf 'zenoh:\n  listen: [tcp/127.0.0.1:%s]\n' "$PORT"; } >"$TMP/zenoh.yaml"
run() { # name config [subscriber]
  local out=$TMP/$1.out
  "$BIN" sim "$2" --realtime --headless --out "$TMP/run-$1" >"$out" 2>&1 &
  local pid=$!
  if [ -n "${3:-}" ]; then
    sleep 2
    target/pyenv/bin/python tests/dev/zenoh_sub.py "tcp/127.0.0.1:$PORT" $((S - 4)) | python3 -c "import json,sys; v=json.load(sys.stdin); print(f'  subscriber: {v[\"total\"]} samples on {len(v[\"per_key\"])} keys')"
  fi
  wait $pid
  echo "$1: $(grep -a 'control loop:' "$out")"
}
for r in $(seq "$ROUNDS"); do
  run "off-$r" "$TMP/off.yaml"
  run "zenoh+subscriber-$r" "$TMP/zenoh.yaml" sub
done
