#!/usr/bin/env bash
# Issue 16, indicative: CPU and RSS of `flockd sim config/grid-49.yaml --realtime --headless` (the live
# threads over udp:// to the simulated world with 49 emulated Crazyflies, all one process), sampled
# from 12 s to 32 s, then CPU seconds per thread. Usage: tests/dev/cpu49.sh [BIN] (default release).
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${1:-target/release/flockd}
"$BIN" sim config/grid-49.yaml --realtime --headless --out /tmp/rt49 > /tmp/rt49.log 2>&1 &
PID=$!
sleep 12
read -r -a a < /proc/$PID/stat; c0=$(( ${a[13]} + ${a[14]} )); t0=$(date +%s.%N)
rss=()
for i in $(seq 10); do sleep 2; rss+=("$(awk '/VmRSS/ {printf "%.1f", $2/1024}' /proc/$PID/status)"); done
read -r -a a < /proc/$PID/stat; c1=$(( ${a[13]} + ${a[14]} )); t1=$(date +%s.%N)
echo "CPU $(python3 -c "print(round(($c1-$c0)/100/($t1-$t0)*100,1))") % of one core; RSS MB every 2 s: ${rss[*]}"
# per thread
for t in /proc/$PID/task/*; do n=$(cat $t/comm); read -r -a s < $t/stat; echo "$n $(( ${s[13]} + ${s[14]} ))"; done | sort -k2 -n -r | head -8
wait $PID || true
grep -a "control loop:" /tmp/rt49.log | tail -1
tail -1 /tmp/rt49.log
