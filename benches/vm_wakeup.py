#!/usr/bin/env python3
"""Control measurement for the live latency bench: how late does a bare SCHED_FIFO loop wake
on this host? Sleeps to absolute 5 ms deadlines 1200 times and prints the lateness p50 / p99 /
max in microseconds. Run it idle and with a competing load; when an idle vCPU wakes late here,
the daemon's thread hand-offs (mocap -> control -> radio) are late by as much each.
Usage: python3 benches/vm_wakeup.py   (as root for SCHED_FIFO; otherwise normal priority)."""
import os
import time

try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(60))
except (PermissionError, AttributeError) as e:
    print("no SCHED_FIFO:", e)
t0 = time.monotonic()
late = []
for k in range(1, 1201):
    d = t0 + 0.005 * k
    w = d - time.monotonic()
    if w > 0:
        time.sleep(w)
    late.append((time.monotonic() - d) * 1e6)
late.sort()
n = len(late)
print("p50 %.0f p99 %.0f max %.0f us" % (late[n // 2], late[int(n * 0.99)], late[-1]))
