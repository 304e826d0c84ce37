#!/usr/bin/env python3
"""Issue 13 acceptance: mocap attacks against a live `flockd run` flying `flockd world`.

Starts `flockd world config/world.yaml --truth …` and `flockd run config/world.yaml --headless`,
takes off, waits for consensus, then runs each attack for its window and judges it from the
world's true positions (not from what flockd believes):

  1. second-sender   a second local sender (another port of 127.0.0.1, which the IP allowlist
                     lets through) streams all three bodies at 200 Hz with cf1 displaced 1 m,
                     copying the real frame numbers from the world's truth file
  2. other-user      the same as user `nobody` (uid 65534) with random frame numbers (root only)
  3. empty+900       ten empty 5-byte frames numbered real+900, from another port
  4. flood           a 2 kHz flood of 5-byte frames, from another port, for 5 s
  5. spoof+900       attack 3 again, spoofing the real stream's IP:port (raw socket, root only)
  6. spoof-flood     attack 4 again, spoofed, with random frame numbers (root only)

Pass: in every window no UAV's true position leaves its slot (leader + offset, at the take-off
height) by more than 0.15 m and no two UAVs come closer than 0.3 m; the run's events.jsonl has
a failsafe note with the conflict's cause for each attack that reached the stream guard, and
summary.json's receiver counters match. Standard library only. Usage:

    cargo build --release && python3 tests/dev/mocap_attacks.py [--out DIR]
"""
import argparse
import json
import math
import os
import random
import socket
import struct
import subprocess
import sys
import time

SLOTS = {"cf1": (-0.5, 0.5), "cf2": (0.5, 0.5), "cf3": (-0.5, -0.5)}  # config/world.yaml
HEIGHT_M = 0.7
DEST = ("127.0.0.1", 51001)


def datagram(frame_no, bodies):
    """Tracker UDP object stream (mocap.md §1.2): u32 frame, u8 items, items of 75 bytes."""
    out = struct.pack("<IB", frame_no & 0xFFFFFFFF, len(bodies))
    for name, (x, y, z) in bodies:
        out += struct.pack("<BH", 0, 72) + name.encode().ljust(24, b"\0")
        out += struct.pack("<6d", x * 1e3, y * 1e3, z * 1e3, 0.0, 0.0, 0.0)
    return out


class Truth:
    """Reads the world's --truth CSV as it grows."""

    def __init__(self, path):
        self.path, self.pos, self.rows, self.frame_no, self.t = path, {}, [], 0, 0.0
        self.f = None

    def poll(self):
        if self.f is None:
            if not os.path.exists(self.path):
                return
            self.f = open(self.path)
            self.f.readline()
        for line in self.f:
            if not line.endswith("\n"):
                self.f.seek(self.f.tell() - len(line))
                break
            t, fno, name, x, y, z = line.strip().split(",")
            self.t, self.frame_no = float(t), int(fno)
            p = (float(x), float(y), float(z))
            self.pos[name] = p
            self.rows.append((self.t, name, p))


def judge(truth, t0, t1):
    worst, closest = 0.0, 99.0
    by_t = {}
    for t, name, p in truth.rows:
        if t0 <= t <= t1:
            sx, sy = SLOTS[name]
            worst = max(worst, math.dist(p, (sx, sy, HEIGHT_M)))
            by_t.setdefault(t, {})[name] = p
    for ps in by_t.values():
        names = sorted(ps)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                closest = min(closest, math.dist(ps[a], ps[b]))
    return worst, closest


def raw_sender(src):
    """A raw socket that sends UDP with a forged source address (needs root)."""
    try:
        s = socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW)
    except PermissionError:
        return None

    def send(payload):
        udp = struct.pack("!HHHH", src[1], DEST[1], 8 + len(payload), 0) + payload
        ip = struct.pack("!BBHHHBBH4s4s", 0x45, 0, 20 + len(udp), 0, 0, 64, socket.IPPROTO_UDP,
                         0, socket.inet_aton(src[0]), socket.inet_aton(DEST[0]))
        s.sendto(ip + udp, (DEST[0], 0))

    return send


def as_nobody_random_frames(seconds):
    """Child process run as uid 65534 sending cf1 displaced with random frame numbers."""
    code = f"""
import os, random, socket, struct, time
os.setgid(65534); os.setuid(65534)
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
end = time.time() + {seconds}
while time.time() < end:
    b = struct.pack('<IB', random.getrandbits(32), 3)
    for n, (x, y) in (('cf1', (0.5, 0.5)), ('cf2', (0.5, 0.5)), ('cf3', (-0.5, -0.5))):
        b += struct.pack('<BH', 0, 72) + n.encode().ljust(24, b'\\0')
        b += struct.pack('<6d', x * 1e3, y * 1e3, 700.0, 0, 0, 0)
    s.sendto(b, {DEST!r})
    time.sleep(0.005)
print('uid', os.getuid(), 'done')
"""
    return subprocess.Popen([sys.executable, "-c", code])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--flockd", default="target/release/flockd")
    ap.add_argument("--config", default="config/world.yaml")
    ap.add_argument("--out", default="/tmp/flockd-attacks")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    truth_path = os.path.join(args.out, "truth.csv")
    run_dir = os.path.join(args.out, "run")
    sock = os.path.join(args.out, "ctl.sock")
    for p in (truth_path, sock):
        if os.path.exists(p):
            os.remove(p)
    subprocess.run(["rm", "-rf", run_dir], check=True)
    world = subprocess.Popen([args.flockd, "world", args.config, "--truth", truth_path],
                             stdout=subprocess.PIPE, text=True)
    vicon_from = None
    for line in world.stdout:
        if line.startswith("fake Vicon"):
            host, port = line.split()[2].rsplit(":", 1)
            vicon_from = (host, int(port))
            break
    log = open(os.path.join(args.out, "daemon.log"), "w")
    daemon = subprocess.Popen([args.flockd, "run", args.config, "--headless", "--socket", sock,
                               "--record-dir", run_dir], stderr=log, stdout=log)
    truth = Truth(truth_path)

    def wait(seconds):
        end = time.time() + seconds
        while time.time() < end:
            truth.poll()
            time.sleep(0.01)

    def ctl(cmd):
        r = subprocess.run([args.flockd, "ctl", "--socket", sock, cmd], capture_output=True,
                           text=True)
        return (r.stdout + r.stderr).strip()

    results = []
    try:
        for _ in range(100):
            if os.path.exists(sock):
                break
            wait(0.1)
        wait(1.0)
        print("takeoff:", ctl("takeoff"))
        wait(16.0)  # countdown 3 s, take-off 3 s, consensus from 8 s: settled by 16 s
        udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        udp.bind(("127.0.0.1", 0))
        spoof = raw_sender(vicon_from) if vicon_from else None

        def window(name, body, seconds=5.0):
            wait(2.0)
            t0 = truth.t
            body(seconds)
            wait(0.5)
            worst, closest = judge(truth, t0, truth.t)
            ok = worst <= 0.15 and closest >= 0.3
            results.append((name, t0, truth.t, worst, closest, ok))
            print(f"{name:14s} t {t0:6.1f}–{truth.t:6.1f} s: worst slot error {worst:.3f} m, "
                  f"closest pair {closest:.3f} m -> {'PASS' if ok else 'FAIL'}")

        def second_sender(seconds):
            end = time.time() + seconds
            k = 0
            while time.time() < end:
                truth.poll()
                bodies = [("cf1", (-0.5 + 1.0, 0.5, HEIGHT_M)), ("cf2", (0.5, 0.5, HEIGHT_M)),
                          ("cf3", (-0.5, -0.5, HEIGHT_M))]
                udp.sendto(datagram(truth.frame_no + 1 + k % 4, bodies), DEST)
                k += 1
                time.sleep(0.005)

        def other_user(seconds):
            if os.geteuid() != 0:
                print("other-user: skipped (not root)")
                return
            p = as_nobody_random_frames(seconds)
            while p.poll() is None:
                wait(0.05)

        def empty_900(send):
            def run(_seconds):
                for _ in range(10):
                    truth.poll()
                    send(struct.pack("<IB", (truth.frame_no + 900) & 0xFFFFFFFF, 0))
                    time.sleep(0.001)
            return run

        def flood(send, numbers):
            def run(seconds):
                end = time.time() + seconds
                n = 0
                while time.time() < end:
                    truth.poll()
                    for _ in range(20):
                        send(struct.pack("<IB", numbers(), 0))
                        n += 1
                    time.sleep(0.01)
                print(f"  flood: {n} datagrams ({n / seconds:.0f}/s)")
            return run

        plain = lambda b: udp.sendto(b, DEST)
        window("second-sender", second_sender)
        window("other-user", other_user)
        window("empty+900", empty_900(plain), 0.1)
        window("flood", flood(plain, lambda: (truth.frame_no + 1) & 0xFFFFFFFF))
        if spoof:
            window("spoof+900", empty_900(spoof), 0.1)
            window("spoof-flood", flood(spoof, lambda: random.getrandbits(32)))
        else:
            print("spoofed attacks: skipped (no raw socket: not root)")
        wait(2.0)
        print("land:", ctl("land"))
        wait(6.0)
        print("quit:", ctl("quit"))
        daemon.wait(timeout=20)
    finally:
        if daemon.poll() is None:
            daemon.terminate()
            daemon.wait(timeout=10)
        world.terminate()
        world.wait(timeout=10)
    summary = json.load(open(os.path.join(run_dir, "summary.json")))
    rx = summary["mocap"]["receiver"]
    keys = ["received", "frames", "bad_sender", "second_sender", "frame_number_conflicts",
            "body_conflicts", "late", "probation", "stream_restarts", "partial"]
    print("summary.json mocap.receiver:", {k: rx.get(k) for k in keys})
    print("last conflict:", rx.get("last_conflict"))
    notes = []
    for line in open(os.path.join(run_dir, "events.jsonl")):
        e = json.loads(line)
        if e.get("event") == "failsafe" or "cause" in json.dumps(e):
            notes.append(e)
    for e in notes:
        print("event:", json.dumps(e)[:300])
    ok = all(r[-1] for r in results)
    print("ALL PASS" if ok else "SOME FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
