"""Dev-only (issue 16): cflib as a third-party client of `flockd world` for the host-cost
comparison in tests/dev/cflib_cost.sh. Opens each udp:// URI with cflib's Crazyflie (TOCs
downloaded as cflib does at connect), then sends every Crazyflie a legacy setpoint and an extpos
at RATE Hz for SECONDS, and prints the process CPU time per packet it sent (all of cflib's
threads: time.process_time()). Never a runtime dependency of flockd.

usage: cflib_client.py RATE SECONDS URI [URI ...]
"""
import sys
import threading
import time

import cflib.crtp
from cflib.crazyflie import Crazyflie


def main():
    rate_hz = float(sys.argv[1])
    seconds = float(sys.argv[2])
    uris = sys.argv[3:]
    cflib.crtp.init_drivers()
    cfs = []
    for uri in uris:
        cf = Crazyflie(rw_cache="/tmp/cflib-cost-cache")
        up = threading.Event()
        cf.connected.add_callback(lambda _uri, up=up: up.set())
        cf.connection_failed.add_callback(lambda _uri, msg: print("connection failed", msg))
        cf.open_link(uri)
        if not up.wait(30):
            print(f"cflib: {uri} did not connect in 30 s", file=sys.stderr)
            sys.exit(1)
        cfs.append(cf)
    period = 1.0 / rate_hz
    sent = 0
    cpu0 = time.process_time()
    t0 = time.monotonic()
    next_t = t0
    k = 0
    while time.monotonic() - t0 < seconds:
        for i, cf in enumerate(cfs):
            cf.commander.send_setpoint(0.0, 0.0, 0.0, 0)
            cf.extpos.send_extpos(0.1 * i, 0.0, 0.01 * (k % 10))
            sent += 2
        k += 1
        next_t += period
        time.sleep(max(0.0, next_t - time.monotonic()))
    cpu = time.process_time() - cpu0
    wall = time.monotonic() - t0
    print(f"cflib: {sent} packets in {wall:.1f} s, process CPU {cpu:.3f} s, "
          f"{cpu / sent * 1e6:.1f} us per packet")
    for cf in cfs:
        cf.close_link()


main()
