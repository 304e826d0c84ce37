#!/usr/bin/env bash
# Drives the operator's status view of `flockd sim --realtime` through tmux, at 80 and at 160
# columns at once: in flight (consensus), after a failsafe (the simulated Vicon stops at 12 s of
# the script: every UAV is handed to its onboard commander) and after a kill (k). Checks the fields
# each time and that no line is wider than the terminal; prints the captures.
# Usage: tests/tmux_view.sh   (FLOCKD_BIN overrides the binary; default target/debug/flockd)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${FLOCKD_BIN:-${CARGO_TARGET_DIR:-target}/debug/flockd}
command -v tmux >/dev/null || { echo "skipped: tmux not installed"; exit 0; }
[ -x "$BIN" ] || { echo "no binary $BIN (cargo build -p flockd first)"; exit 1; }
TMP=$(mktemp -d "${TMPDIR:-/tmp}/flockd-tmux-XXXXXX")
S=flockd-view-$$
cleanup() {
  for w in 80 160; do tmux kill-session -t "$S-$w" 2>/dev/null || true; done
  rm -rf "$TMP"
}
trap cleanup EXIT
# config/sim.yaml's swarm (script: take off at 0 s, consensus at 5 s), its Vicon stopping at 12 s.
sed -e "s#out_dir: runs#out_dir: $TMP/runs#" -e 's/duration_s: 30/duration_s: 40/' config/sim.yaml >"$TMP/view.yaml"
printf '  faults:\n    - { at_s: 12, kind: mocap-stop }\n' >>"$TMP/view.yaml"
for w in 80 160; do
  tmux new-session -d -s "$S-$w" -x "$w" -y 50 \
    "$BIN sim $TMP/view.yaml --realtime --out $TMP/run-$w --log $TMP/log-$w; echo EXITED \$?; sleep 30"
done

screen() { tmux capture-pane -p -J -t "$S-$1"; }
wait_for() { # width, pattern, seconds
  local w=$1 pat=$2 secs=${3:-30} i
  for ((i = 0; i < secs * 10; i++)); do
    if screen "$w" | grep -q -- "$pat"; then
      return 0
    fi
    sleep 0.1
  done
  echo "FAIL ($w columns): never saw '$pat'"; screen "$w"; echo "--- log"; tail -20 "$TMP/log-$w"
  exit 1
}
fields() { # width, step, pattern...
  local w=$1 step=$2 pat
  shift 2
  local cap
  cap=$(screen "$w")
  for pat in "$@"; do
    grep -q -- "$pat" <<<"$cap" || { echo "FAIL ($w columns, $step): no '$pat'"; echo "$cap"; exit 1; }
  done
  local long
  long=$(awk -v w="$w" 'length($0) > w' <<<"$cap")
  [ -z "$long" ] || { echo "FAIL ($w columns, $step): lines wider than the terminal:"; echo "$long"; exit 1; }
  echo "--- $w columns, $step:"
  sed -e :a -e '/^\n*$/{$d;N;ba' -e '}' <<<"$cap"
}

for w in 80 160; do wait_for "$w" "state: consensus" 40; done
sleep 2
for w in 80 160; do
  fields "$w" "in flight" "state: consensus" "Crazyflies ready to fly 3/3, armed 3/3" "run folder: $TMP/run-$w" \
    "mocap->radio p50" "loop period p50" "slot_m" "thrust" "cf2:0\." "cf1 consensus" "fresh" \
    "mocap [0-9]* Hz"
done
# The failsafe first (mocap_stale), then each UAV handed to its onboard commander.
for w in 80 160; do wait_for "$w" "after FAILSAFE" 30; wait_for "$w" "onboard-land" 10; done
for w in 80 160; do
  fields "$w" "after the failsafe" "FAILSAFE t=" "mocap_stale cf1" "onboard-land" "stale" \
    "press a (or"
done
for w in 80 160; do tmux send-keys -t "$S-$w" k; done
for w in 80 160; do wait_for "$w" "state: killed" 10; wait_for "$w" "armed 0/3" 10; done
for w in 80 160; do
  fields "$w" "after the kill" "state: killed" "last key: sent kill" "cf1 killed" "armed 0/3"
done
for w in 80 160; do tmux send-keys -t "$S-$w" q; done
for w in 80 160; do wait_for "$w" "EXITED 0" 30; done
echo "tmux view test passed"
