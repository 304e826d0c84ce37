#!/usr/bin/env bash
# Drives the real `flockd run` terminal through tmux send-keys, on emulated dongles and mocap:
# take off (t) → hover, consensus (c), land (l) → idle, take off again, kill (k) → killed, quit (q).
# Each step waits for the status view (captured from the tmux pane) to show the expected state.
# Usage: tests/tmux_keys.sh [config]   (FLOCKD_BIN overrides the binary; default target/debug/flockd)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${FLOCKD_BIN:-${CARGO_TARGET_DIR:-target}/debug/flockd}
CONFIG=${1:-config/lab.yaml}
command -v tmux >/dev/null || { echo "skipped: tmux not installed"; exit 0; }
[ -x "$BIN" ] || { echo "no binary $BIN (cargo build -p flockd first)"; exit 1; }
TMP=$(mktemp -d /tmp/flockd-tmux-XXXXXX)
SOCK=$TMP/flockd.sock
LOG=$TMP/flockd.log
S=flockd-keys-$$
cleanup() { tmux kill-session -t "$S" 2>/dev/null || true; rm -rf "$TMP"; }
trap cleanup EXIT
tmux new-session -d -s "$S" -x 220 -y 50 \
  "$BIN run $CONFIG --emulated --no-script --socket $SOCK --record-dir $TMP/run --log $LOG; echo EXITED \$?; sleep 30"

wait_for() { # pattern, seconds
  local pat=$1 secs=${2:-20} i
  for ((i = 0; i < secs * 10; i++)); do
    if tmux capture-pane -p -t "$S" | grep -q -- "$pat"; then
      echo "ok: saw '$pat'"
      return 0
    fi
    sleep 0.1
  done
  echo "FAIL: never saw '$pat'"; tmux capture-pane -p -t "$S"; echo "--- log"; tail -20 "$LOG"
  exit 1
}
key() { echo "key: $1"; tmux send-keys -t "$S" "$1"; }
# As an operator would: take off once every Crazyflie's row says it may fly ("armed": its
# telemetry is in and its supervisor past its pre-flight checks; before that preflight refuses).
wait_ready() {
  local i
  for ((i = 0; i < 200; i++)); do
    if [ "$(tmux capture-pane -p -t "$S" | grep -cE '^cf[0-9]+ +idle +armed ')" = 3 ]; then
      echo "ok: 3 Crazyflies ready to fly"
      return 0
    fi
    sleep 0.1
  done
  echo "FAIL: not every Crazyflie ready to fly"; tmux capture-pane -p -t "$S"; exit 1
}

wait_for "state: idle"
wait_ready; key t; wait_for "state: hover"
key c; wait_for "state: consensus"
key l; wait_for "state: landing"; wait_for "state: idle"
wait_ready; key t; wait_for "state: hover"
key k; wait_for "state: killed"
grep -q "emergency stop sent to every Crazyflie" "$LOG" && echo "ok: radio thread sent the emergency stop"
tmux capture-pane -p -t "$S" | head -6
key q; wait_for "EXITED 0"
echo "tmux key test passed"
