#!/usr/bin/env bash
# Issue 16, dev-only: host cost per radio packet, flockd against cflib, over udp:// to one
# `flockd world` in one run. The world serves 6 emulated Crazyflies on 127.0.0.1:19850-19855;
# `flockd run config/world.yaml` flies cf1-cf3 (take-off by `flockd ctl takeoff`, then its
# script: consensus), and cflib (tests/dev/cflib_client.py, Crazyflie + commander + extpos)
# sends cf4-cf6 a setpoint and an extpos at 100 Hz each. From 10 s to 25 s of the world it
# reads flockd's CPU time (/proc schedstat: the udp:// link thread, and the whole process) and
# the world's datagram counts per Crazyflie (`--stats-every 1`), and divides.
# Usage: tests/dev/cflib_cost.sh [BIN]   (default target/release/flockd; needs target/pyenv
# with cflib: bash tests/dev/pyenv.sh cflib)
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${1:-target/release/flockd}
PY=${PY:-target/pyenv/bin/python}
W=$(mktemp -d /tmp/flockd-cost-XXXXXX)
python3 - "$W/world6.yaml" <<'PYEOF'
import sys
s = open("config/world.yaml").read()
extra = "".join(
    f"  cf{k}:\n    uri: udp://127.0.0.1:{19849 + k}\n"
    f"    initial_position_m: [{-1.5 + 0.5 * (k - 4)}, -1.2, 0.0]\n"
    f"    offset_m: [{-1.5 + 0.5 * (k - 4)}, -1.2, 0.0]\n" for k in (4, 5, 6))
s = s.replace("\nmocap:", extra + "\nmocap:", 1)
s = s.replace("    - [cf2, cf3]\n", "    - [cf2, cf3]\n    - [cf4, cf5]\n    - [cf5, cf6]\n", 1)
s = s.replace("pinning: { cf1: 1, cf2: 1, cf3: 1 }", "pinning: { cf1: 1, cf2: 1, cf3: 1, cf4: 1, cf5: 1, cf6: 1 }", 1)
open(sys.argv[1], "w").write(s)
PYEOF
# wait_ready SOCKET: until every Crazyflie may fly (tests/dev/ready.sh).
source tests/dev/ready.sh
cleanup() { kill "${FPID:-}" "${WPID:-}" "${CPID:-}" 2>/dev/null || true; }
trap cleanup EXIT
T0=$(date +%s.%N)
"$BIN" world "$W/world6.yaml" --seconds 32 --stats-every 1 > "$W/world.log" 2>&1 &
WPID=$!
sleep 0.3
"$BIN" run config/world.yaml --headless --no-record --socket "$W/sock" > "$W/run.log" 2>&1 &
FPID=$!
wait_ready "$W/sock"
"$BIN" ctl --socket "$W/sock" takeoff > /dev/null
"$PY" tests/dev/cflib_client.py 100 24 udp://127.0.0.1:19853 udp://127.0.0.1:19854 udp://127.0.0.1:19855 > "$W/cflib.log" 2>&1 &
CPID=$!
at() { python3 -c "import time; time.sleep(max(0, $T0 + $1 - time.time()))"; }
cpu() { # ns on CPU: the udp:// thread, the whole process
  local t u=0
  for t in /proc/$FPID/task/*; do [ "$(cat "$t/comm")" = flockd-udp ] && u=$(cut -d' ' -f1 "$t/schedstat"); done
  local all=0 s
  for t in /proc/$FPID/task/*; do s=$(cut -d' ' -f1 "$t/schedstat"); all=$((all + s)); done
  echo "$u $all"
}
at 10; read -r u0 a0 < <(cpu)
at 25; read -r u1 a1 < <(cpu)
wait "$CPID" || true
wait "$WPID" || true
"$BIN" ctl --socket "$W/sock" quit > /dev/null 2>&1 || true
# Let the daemon land and exit (its ports free) before reporting.
for _ in $(seq 150); do kill -0 "$FPID" 2>/dev/null || break; sleep 0.1; done
python3 - "$W/world.log" "$W/cflib.log" "$u0" "$u1" "$a0" "$a1" <<'PYEOF'
import re, sys
wlog, clog = sys.argv[1], sys.argv[2]
u0, u1, a0, a1 = map(int, sys.argv[3:7])
rows = {}
for line in open(wlog):
    m = re.match(r"stats t=([\d.]+) (cf\d): (\d+) datagrams received \((\d+) null probes", line)
    if m:
        rows.setdefault(float(m[1]), {})[m[2]] = (int(m[3]), int(m[4]))
def near(t):
    return rows[min(rows, key=lambda x: abs(x - t))]
r10, r25 = near(10.0), near(25.0)
fl = sum(r25[c][0] - r10[c][0] for c in ("cf1", "cf2", "cf3"))
fl_probes = sum(r25[c][1] - r10[c][1] for c in ("cf1", "cf2", "cf3"))
cf = sum(r25[c][0] - r10[c][0] for c in ("cf4", "cf5", "cf6"))
print(f"flockd: {fl} datagrams to cf1-cf3 in 15 s ({fl_probes} of them null probes)")
print(f"  udp:// link thread {(u1 - u0) / 1e6:.1f} ms CPU = {(u1 - u0) / 1e3 / fl:.2f} us per packet")
print(f"  whole daemon {(a1 - a0) / 1e6:.1f} ms CPU = {(a1 - a0) / 1e3 / fl:.2f} us per packet")
print(f"cflib (world counts): {cf} datagrams to cf4-cf6 in 15 s")
print("  " + open(clog).read().strip().splitlines()[-1])
m = re.search(r"([\d.]+) us per packet", open(clog).read())
if m:
    c = float(m[1])
    print(f"ratio cflib / flockd per packet: link thread {c / ((u1 - u0) / 1e3 / fl):.1f}x, whole daemon {c / ((a1 - a0) / 1e3 / fl):.1f}x")
PYEOF
grep -a "control loop:" "$W/run.log" | tail -1 || true
