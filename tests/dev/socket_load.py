#!/usr/bin/env python3
"""Issue 13 item 6 measurement: `flockd run config/lab.yaml --emulated --headless --no-record`
with 2,000 idle connections on its control socket and one client sending a 64 MiB line; report
the daemon's VmRSS and open fds, what the long line got back, and how long `flockd ctl status`
takes meanwhile. Standard library only.

    cargo build --release && python3 tests/dev/socket_load.py
"""
import os
import socket
import subprocess
import sys
import time


def rss_kb(pid):
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def main():
    flockd = sys.argv[1] if len(sys.argv) > 1 else "target/release/flockd"
    sock = f"/tmp/flockd-socket-load-{os.getpid()}.sock"
    d = subprocess.Popen([flockd, "run", "config/lab.yaml", "--emulated", "--headless",
                          "--no-record", "--socket", sock], stderr=subprocess.DEVNULL)
    try:
        for _ in range(100):
            if os.path.exists(sock):
                break
            time.sleep(0.1)
        time.sleep(1.0)
        before = rss_kb(d.pid)
        idle = []
        for _ in range(2000):
            c = socket.socket(socket.AF_UNIX)
            c.connect(sock)
            idle.append(c)
        big = socket.socket(socket.AF_UNIX)
        big.connect(sock)
        big.settimeout(5)
        chunk = b"x" * (1 << 20)
        sent, answer = 0, b""
        try:
            while sent < 64 << 20:
                sent += big.send(chunk)
        except OSError as e:
            answer = f"(send stopped: {e})".encode()
        try:
            answer = big.recv(200) or answer
        except OSError:
            pass
        t0 = time.time()
        r = subprocess.run([flockd, "ctl", "--socket", sock, "status"], capture_output=True,
                           text=True, timeout=10)
        dt_ms = (time.time() - t0) * 1e3
        fds = len(os.listdir(f"/proc/{d.pid}/fd"))
        print(f"VmRSS before {before / 1024:.1f} MB, with 2000 idle connections and a 64 MiB line "
              f"{rss_kb(d.pid) / 1024:.1f} MB; {fds} fds; the long line ({sent} bytes sent) got "
              f"{answer[:80]!r}; `flockd ctl status` rc {r.returncode} in {dt_ms:.0f} ms: "
              f"{r.stdout.splitlines()[0] if r.stdout else r.stderr.strip()}")
        for c in idle:
            c.close()
        big.close()
    finally:
        d.terminate()
        d.wait(timeout=10)
        if os.path.exists(sock):
            os.remove(sock)


if __name__ == "__main__":
    main()
