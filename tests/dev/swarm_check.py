"""Issue 16's swarm figures from a run folder: every UAV took off (true z > 0.5 m at some point),
the median slot error (true position vs leader + offset, 3-D) in consensus after SETTLE_S
(default 10 s) and before the push, the closest pair (true positions, both above 0.2 m), and the
mean link quality. Prints one JSON object.

Usage: python3 tests/dev/swarm_check.py RUN_DIR [SETTLE_S]
"""
import csv
import json
import math
import statistics
import sys
from collections import defaultdict
from pathlib import Path




def main(run, settle_s):
    run = Path(run)
    summary = json.loads((run / "summary.json").read_text())
    push = summary.get("push") or {}
    push_t = push.get("start_s", math.inf)
    # Slots from config.resolved.yaml: robots.<name>.offset_m and graph leader.
    # (robots in config order: ticks.csv's `uav` is the index).
    offsets, leader = {}, [0.0, 0.0, 0.7]
    for line in (run / "config.resolved.yaml").read_text().splitlines():
        s = line.strip()
        if s.startswith("offset_m:"):
            offsets[str(len(offsets))] = json.loads(s.split(":", 1)[1])
        if s.startswith("leader_m:"):
            leader = json.loads(s.split(":", 1)[1])
    max_z = defaultdict(float)
    errs, quality = [], []
    by_t = defaultdict(dict)
    with open(run / "ticks.csv") as f:
        for r in csv.DictReader(f):
            t = float(r["t_s"])
            u = r["uav"]
            p = (float(r["true_x_m"]), float(r["true_y_m"]), float(r["true_z_m"]))
            max_z[u] = max(max_z[u], p[2])
            if r["link_quality"]:
                quality.append(float(r["link_quality"]))
            if t >= 0:
                by_t[t][u] = p
            if r["state"] == "consensus" and settle_s <= t < push_t and u in offsets:
                o = offsets[u]
                slot = (leader[0] + o[0], leader[1] + o[1], leader[2] + o[2])
                errs.append(math.dist(p, slot))
    closest = math.inf
    for t, ps in by_t.items():
        air = [p for p in ps.values() if p[2] > 0.2]
        for i in range(len(air)):
            for j in range(i + 1, len(air)):
                closest = min(closest, math.dist(air[i], air[j]))
    print(json.dumps({
        "uavs": len(max_z),
        "took_off": sum(1 for z in max_z.values() if z > 0.5),
        "median_slot_err_m": statistics.median(errs) if errs else None,
        "p95_slot_err_m": sorted(errs)[int(0.95 * len(errs))] if errs else None,
        "closest_pair_m": closest,
        "mean_link_quality": statistics.mean(quality) if quality else None,
    }))


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 10.0)
