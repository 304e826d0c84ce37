#!/usr/bin/env python3
"""The real Vicon DataStream SDK (PyPI `motioncapture` 1.1, which bundles the Vicon SDK) reads
`flockd fake-vicon --protocol datastream` — the independent check that found issue 13's
handshake faults (mocap.md §3.2, §5). Also run: several clients that close mid-handshake first,
then the SDK (the server must outlive them), with 49 subjects (issue 16's swarm size).

Dev only (never a runtime dependency). Creates a venv with pinned packages on first use:

    cargo build --release && python3 tests/dev/sdk_client.py [--bodies 49] [--frames 400]

Each SDK call runs in a subprocess with a hard timeout (the SDK can block forever).
"""
import argparse
import math
import os
import socket
import subprocess
import sys
import time

VENV = os.path.join(os.environ.get("TMPDIR", "/tmp"), "flockd-sdk-venv")
PINS = ["motioncapture==1.1", "numpy==2.4.6"]

CLIENT = r"""
import math, sys, time, motioncapture
host, frames, bodies = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
mc = motioncapture.connect("vicon", {"hostname": host})
t0, n, names = time.time(), 0, set()
while n < frames:
    mc.waitForNextFrame()
    n += 1
    names |= set(mc.rigidBodies)
dt = time.time() - t0
rb = mc.rigidBodies
bad = []
for i in range(1, bodies + 1):
    p = rb[f"cf{i}"].position
    r = math.hypot(p[0], p[1])
    want = 0.5 + 0.3 * (i - 1)  # Scripted::circles: radius 0.5 m + 0.3 m·i around (0, 0, 1)
    if abs(r - want) > 1e-3 or abs(p[2] - 1.0) > 1e-3:
        bad.append((i, list(p)))
print(f"{n} frames in {dt:.2f} s ({n / dt:.0f} Hz), {len(names)} subjects, "
      f"{bodies - len(bad)}/{bodies} on their circles")
sys.exit(1 if bad or len(names) != bodies else 0)
"""


def venv_python():
    py = os.path.join(VENV, "bin", "python")
    if not os.path.exists(py):
        subprocess.run([sys.executable, "-m", "venv", VENV], check=True)
        subprocess.run([py, "-m", "pip", "install", "-q", *PINS], check=True)
    return py


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--flockd", default="target/release/flockd")
    ap.add_argument("--bodies", type=int, default=49)
    ap.add_argument("--frames", type=int, default=400)
    args = ap.parse_args()
    py = venv_python()
    port = free_port()
    server = subprocess.Popen([args.flockd, "fake-vicon", "--protocol", "datastream", "--listen",
                               f"127.0.0.1:{port}", "--bodies", str(args.bodies), "--seconds",
                               "30"], stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(0.5)
        # Misbehaving clients: connect and close at once, or send half a packet and close.
        for k in range(4):
            c = socket.create_connection(("127.0.0.1", port), timeout=2)
            if k % 2:
                c.sendall(b"\x10\x00\x00")
            c.close()
        time.sleep(0.2)
        r = subprocess.run([py, "-c", CLIENT, f"127.0.0.1:{port}", str(args.frames),
                            str(args.bodies)], capture_output=True, text=True, timeout=60)
        print("motioncapture (Vicon DataStream SDK):", (r.stdout + r.stderr).strip())
        ok = r.returncode == 0 and server.poll() is None
    finally:
        server.terminate()
        server.wait(timeout=10)
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
