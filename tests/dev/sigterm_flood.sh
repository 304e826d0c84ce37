#!/usr/bin/env bash
# Issue 12 check, by hand (not in CI): `flockd world` + `flockd run` flying, 4 clients flood the
# control socket with ordinary commands, then SIGTERM: the swarm must land and the daemon exit 0
# within 10 s. Also: SIGKILL of a second daemon 5 s after take-off keeps the take-off in
# events.jsonl. Usage: bash tests/dev/sigterm_flood.sh [path/to/flockd]
set -u
BIN=${1:-target/release/flockd}
D=$(mktemp -d)
"$BIN" world config/world.yaml --seconds 90 >"$D/world.log" 2>&1 &
WORLD=$!
sleep 1
"$BIN" run config/world.yaml --headless --socket "$D/s.sock" --record-dir "$D/run" >"$D/run.log" 2>&1 &
RUN=$!
sleep 3
"$BIN" ctl takeoff --socket "$D/s.sock"
sleep 10
python3 - "$D/s.sock" >"$D/flood.txt" <<'PY' &
import socket, sys, threading, time
path = sys.argv[1]
sent = [0] * 4
def flood(k):
    end = time.time() + 6
    while time.time() < end:
        # The daemon closes a connection refused 100 lines in a row: connect again.
        try:
            s = socket.socket(socket.AF_UNIX); s.connect(path); s.setblocking(False)
        except OSError:
            time.sleep(0.01)
            continue
        while time.time() < end:
            try:
                s.send(b"consensus\nwaypoint\n" * 8); sent[k] += 16
            except BlockingIOError:
                time.sleep(0.0005)
            except OSError:
                break
            try:
                s.recv(65536)
            except BlockingIOError:
                pass
            except OSError:
                break
        s.close()
ts = [threading.Thread(target=flood, args=(k,)) for k in range(4)]
[t.start() for t in ts]; [t.join() for t in ts]
print("lines sent", sum(sent))
PY
FLOOD=$!
sleep 2
T0=$(date +%s.%N)
kill -TERM $RUN
wait $RUN; RC=$?
T1=$(date +%s.%N)
wait $FLOOD
echo "SIGTERM during the flood: exit $RC after $(echo "$T1 - $T0" | bc) s; $(cat "$D/flood.txt")"
grep -o '"from":"[a-z_]*","kind":"state","t_s":[0-9.]*,"to":"[a-z_]*"' "$D/run/events.jsonl" | tail -3
grep -c "rate limited\|rate-limited" "$D/run.log" | sed 's/^/rate-limit warnings: /'
# SIGKILL 5 s after take-off.
"$BIN" run config/world.yaml --headless --socket "$D/s2.sock" --record-dir "$D/run2" >"$D/run2.log" 2>&1 &
RUN2=$!
sleep 3
"$BIN" ctl takeoff --socket "$D/s2.sock"
sleep 5
kill -KILL $RUN2; wait $RUN2 2>/dev/null
echo "SIGKILL 5 s after take-off: events.jsonl $(wc -c <"$D/run2/events.jsonl") bytes, states:" \
  $(grep -o '"to":"[a-z_]*"' "$D/run2/events.jsonl" | tr '\n' ' ')
kill $WORLD 2>/dev/null
echo "(logs in $D)"
