"""Dev-only (issue 16): the 49-UAV grid across two flockd processes on loopback. `flockd world`
serves the 49 emulated Crazyflies (udp://127.0.0.1:19850+i) and the fake Vicon; `flockd run`
(the central daemon) flies those on dongles 0-4 of config/grid-49.yaml's radio plan itself and
those on dongles 5-8 through `flockd radio-node --node b` (their links over Zenoh on
tcp/127.0.0.1:7447). The script takes off, switches to consensus, checks the swarm in flight
from `flockd ctl status` (everyone above 0.5 m, median slot error, closest pair, link
quality), reads the node's transport delay from its log, then kills the node (SIGKILL) and
times the central daemon's failsafe. With KILL=central it kills the central daemon instead and
reads the node's log for its will (its Crazyflies handed to their onboard high-level commanders).
Needs a build with the zenoh feature.

usage: python3 tests/dev/node49.py [BIN]   (default target/release/flockd)
"""
import math
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time

import yaml

BIN = sys.argv[1] if len(sys.argv) > 1 else "target/release/flockd"
# The node starts this long after the central daemon (env NODE_AFTER_S, default 1).
NODE_AFTER_S = float(os.environ.get("NODE_AFTER_S", "1.0"))
W = tempfile.mkdtemp(prefix="flockd-node49-")
cfg = yaml.safe_load(open("config/grid-49.yaml"))
remote = []
for i, (name, r) in enumerate(cfg["robots"].items()):
    dongle = int(r["uri"].split("/")[2])
    r["uri"] = f"udp://127.0.0.1:{19850 + i}"
    if dongle >= 5:
        r["node"] = "b"
        remote.append(name)
cfg["radio"].pop("dongles", None)
volume = cfg["mocap"].get("flight_volume")
cfg["mocap"] = {"kind": "vicon-udp", "bind": "127.0.0.1:51001", "allowed_sender": "127.0.0.1",
                "rate_hz": cfg.get("scenario", {}).get("mocap_rate_hz", 100)}
if volume:
    cfg["mocap"]["flight_volume"] = volume
cfg["zenoh"] = {"listen": ["tcp/127.0.0.1:7447"]}
cfg.setdefault("recording", {})["out_dir"] = W
path = os.path.join(W, "grid-49-node.yaml")
yaml.safe_dump(cfg, open(path, "w"), sort_keys=False)
sock = os.path.join(W, "sock")
env = dict(os.environ, RUST_LOG=os.environ.get("RUST_LOG", "info"))
logs = {k: open(os.path.join(W, f"{k}.log"), "w") for k in ("world", "central", "node")}
world = subprocess.Popen([BIN, "world", path, "--seconds", "90"], stdout=logs["world"], stderr=subprocess.STDOUT, env=env)
time.sleep(0.5)
central = subprocess.Popen([BIN, "run", path, "--headless", "--socket", sock, "--record-dir", os.path.join(W, "run")],
                           stdout=logs["central"], stderr=subprocess.STDOUT, env=env)
time.sleep(NODE_AFTER_S)
node = subprocess.Popen([BIN, "radio-node", path, "--node", "b"], stdout=logs["node"], stderr=subprocess.STDOUT, env=env)


sys.path.insert(0, "python")
import flockd  # noqa: E402  (the repo's Python API, JSON lines over the control socket)

_swarm = None


def ctl(op):
    """Send one command; a refusal is printed, not raised."""
    try:
        getattr(_swarm, op)()
    except flockd.FlockdError as e:
        print(f"  {op}: {e}")


def status():
    global _swarm
    try:
        if _swarm is None:
            _swarm = flockd.Swarm(sock)
        return _swarm.status()
    except (OSError, flockd.FlockdError):
        _swarm = None
        return None


def wait(pred, limit_s, step_s=0.1):
    t = time.time()
    while time.time() - t < limit_s:
        s = status()
        if s and pred(s):
            return s
        time.sleep(step_s)
    return None


def fail(why):
    print("FAILED:", why)
    for p in (node, central, world):
        p.kill()
    print("logs in", W)
    sys.exit(1)


try:
    s = wait(lambda s: len(s["uavs"]) == 49 and all(u["link_ok"] and u["battery_v"] for u in s["uavs"]), 60)
    if not s:
        s = status()
        missing = [(u['name'], u['link_ok'], u['battery_v']) for u in (s or {'uavs': []})['uavs'] if not (u['link_ok'] and u['battery_v'])]
        fail(f"not all connected after 60 s: {len((s or {'uavs': []})['uavs'])} UAVs in the status; not ready: {missing}")
    print(f"49 connected ({len(remote)} through node b)")
    for _ in range(20):
        ctl("takeoff")
        if wait(lambda s: s["state"] != "idle", 1.5):
            break
    s = wait(lambda s: s["state"] == "hover" and all(u["pos_m"][2] > 0.5 for u in s["uavs"]), 30)
    if not s:
        s = status()
        fail(f"no hover: state {s['state']} refusal {s['last_refusal']}")
    ctl("consensus")
    time.sleep(6.0)
    s = status()
    z = [u["pos_m"][2] for u in s["uavs"]]
    errs = [u["slot_err_m"] for u in s["uavs"] if u["slot_err_m"] is not None]
    pos = [u["pos_m"] for u in s["uavs"]]
    closest = min(math.dist(a, b) for i, a in enumerate(pos) for b in pos[:i])
    q_local = statistics.mean(u["link_quality"] for u in s["uavs"] if u["name"] not in remote)
    q_remote = statistics.mean(u["link_quality"] for u in s["uavs"] if u["name"] in remote)
    print(f"in consensus: state {s['state']}, {sum(v > 0.5 for v in z)}/49 above 0.5 m, median slot error "
          f"{statistics.median(errs) * 1000:.1f} mm (max {max(errs) * 1000:.1f}), closest pair {closest:.3f} m "
          f"(controller's positions), link quality local {q_local:.3f} / through the node {q_remote:.3f}, "
          f"failsafes {len(s['failsafes'])}")
    # The node's transport delay so far (logged every 5 s).
    time.sleep(5.5)
    delays = [l for l in open(os.path.join(W, "node.log")) if "transport delay" in l]
    print("node:", delays[-1].strip() if delays else "no delay line yet")
    if os.environ.get("KILL") == "central":
        # The central daemon dies in flight: the node carries out the will.
        t_kill = time.time()
        central.send_signal(signal.SIGKILL)
        line = None
        while time.time() - t_kill < 3 and not line:
            time.sleep(0.005)
            line = next((l for l in open(os.path.join(W, "node.log")) if "handed its Crazyflies" in l), None)
        if not line:
            fail("the node did not carry out the will within 3 s of the central daemon's death")
        print(f"central killed -> node log after {(time.time() - t_kill) * 1000:.0f} ms: {line.strip()}")
        time.sleep(1.0)
        node.send_signal(signal.SIGTERM)
        sys.exit(0)
    # Kill the node; time the central daemon's failsafe.
    t_kill = time.time()
    node.send_signal(signal.SIGKILL)
    s = wait(lambda s: len(s["failsafes"]) > 0, 5, step_s=0.005)
    dt = time.time() - t_kill
    if not s:
        fail("no failsafe after the node was killed")
    print(f"node killed -> failsafe seen over the control socket after {dt * 1000:.0f} ms: {s['failsafes'][0]['message']}")
    s = wait(lambda s: s["state"] in ("landed", "idle"), 20)
    print("then:", s["state"] if s else "still landing after 20 s")
    ctl("quit")
    central.wait(timeout=30)
finally:
    for p in (node, central, world):
        if p.poll() is None:
            p.kill()
print("logs and run folder in", W)
