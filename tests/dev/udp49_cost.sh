#!/usr/bin/env bash
# Issue 16, dev-only: flockd's host cost per radio packet over udp:// at N = 49. `flockd world`
# serves config/grid-49.yaml's 49 Crazyflies on 127.0.0.1:19850-19898 (fake Vicon on
# 127.0.0.1:51001); `flockd run` flies all 49 over udp:// (one udp:// lane), takes off at 1.5 s.
# Between 10 s and 25 s: flockd's CPU (/proc schedstat: the udp:// link thread, the whole
# process) against the datagrams the world counted from it. cflib is not in this run (one cflib
# process per 49 Crazyflies is not how cflib is used; see tests/dev/cflib_cost.sh for N = 3).
# Usage: tests/dev/udp49_cost.sh [BIN]   (default target/release/flockd)
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${1:-target/release/flockd}
W=$(mktemp -d /tmp/flockd-udp49-XXXXXX)
python3 - "$W/udp49.yaml" <<'PYEOF'
import sys, yaml
cfg = yaml.safe_load(open("config/grid-49.yaml"))
for i, r in enumerate(cfg["robots"].values()):
    r["uri"] = f"udp://127.0.0.1:{19850 + i}"
cfg["radio"].pop("dongles", None)
volume = cfg["mocap"].get("flight_volume")
cfg["mocap"] = {"kind": "vicon-udp", "bind": "127.0.0.1:51001", "allowed_sender": "127.0.0.1",
                "rate_hz": cfg.get("scenario", {}).get("mocap_rate_hz", 100)}
if volume:
    cfg["mocap"]["flight_volume"] = volume
yaml.safe_dump(cfg, open(sys.argv[1], "w"), sort_keys=False)
PYEOF
# wait_ready SOCKET: until every Crazyflie may fly (tests/dev/ready.sh).
source tests/dev/ready.sh
cleanup() { kill "${FPID:-}" "${WPID:-}" 2>/dev/null || true; }
trap cleanup EXIT
T0=$(date +%s.%N)
"$BIN" world "$W/udp49.yaml" --seconds 30 --stats-every 1 > "$W/world.log" 2>&1 &
WPID=$!
sleep 0.3
"$BIN" run "$W/udp49.yaml" --headless --no-record --socket "$W/sock" > "$W/run.log" 2>&1 &
FPID=$!
wait_ready "$W/sock"
"$BIN" ctl --socket "$W/sock" takeoff > /dev/null
at() { python3 -c "import time; time.sleep(max(0, $T0 + $1 - time.time()))"; }
cpu() { # ns on CPU: the udp:// thread, the whole process
  local t u=0 all=0 s
  for t in /proc/$FPID/task/*; do [ "$(cat "$t/comm")" = flockd-udp ] && u=$(cut -d' ' -f1 "$t/schedstat"); done
  for t in /proc/$FPID/task/*; do s=$(cut -d' ' -f1 "$t/schedstat"); all=$((all + s)); done
  echo "$u $all"
}
at 10; read -r u0 a0 < <(cpu)
at 25; read -r u1 a1 < <(cpu)
"$BIN" ctl --socket "$W/sock" status 2>/dev/null | head -3 || true
wait "$WPID" || true
"$BIN" ctl --socket "$W/sock" quit > /dev/null 2>&1 || true
for _ in $(seq 150); do kill -0 "$FPID" 2>/dev/null || break; sleep 0.1; done
python3 - "$W/world.log" "$u0" "$u1" "$a0" "$a1" <<'PYEOF'
import re, sys
wlog = sys.argv[1]
u0, u1, a0, a1 = map(int, sys.argv[2:6])
rows = {}
for line in open(wlog):
    m = re.match(r"stats t=([\d.]+) (cf\d+): (\d+) datagrams received \((\d+) null probes", line)
    if m:
        rows.setdefault(float(m[1]), {})[m[2]] = (int(m[3]), int(m[4]))
def near(t):
    return rows[min(rows, key=lambda x: abs(x - t))]
r10, r25 = near(10.0), near(25.0)
names = sorted(r25)
fl = sum(r25[c][0] - r10[c][0] for c in names)
probes = sum(r25[c][1] - r10[c][1] for c in names)
print(f"flockd: {fl} datagrams to {len(names)} Crazyflies in 15 s ({probes} of them null probes)")
print(f"  udp:// link thread {(u1 - u0) / 1e6:.1f} ms CPU = {(u1 - u0) / 1e3 / fl:.2f} us per packet")
print(f"  whole daemon {(a1 - a0) / 1e6:.1f} ms CPU = {(a1 - a0) / 1e3 / fl:.2f} us per packet")
PYEOF
grep -a "control loop:" "$W/run.log" | tail -1 || true
