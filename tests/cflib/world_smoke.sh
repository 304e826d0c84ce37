#!/usr/bin/env bash
# Dev check (not part of CI; needs `pip install cflib`): start `flockd world config/sim.yaml`, then
# let cflib connect to the first emulated Crazyflie over UDP, download its TOCs, set a parameter,
# read a log variable and take off to 0.5 m (tests/cflib/cflib_smoke.py).
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release -q
port=${PORT:-19850}
log=$(mktemp)
./target/release/flockd world config/sim.yaml --port "$port" --seconds 60 >"$log" 2>&1 &
world=$!
trap 'kill $world 2>/dev/null || true; rm -f "$log"' EXIT
for _ in $(seq 50); do grep -q 'fake Vicon' "$log" && break; sleep 0.1; done
cat "$log"
python3 tests/cflib/cflib_smoke.py --uri "udp://127.0.0.1:$port"
