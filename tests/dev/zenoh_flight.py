"""An independent Zenoh client (PyPI `eclipse-zenoh`, dev only) of a flockd daemon with a `zenoh:`
section: takes off and switches to consensus through the Python API (the control socket), then
over Zenoh only: subscribes to `**/pose` and `**/status` for SECONDS and counts per key,
asks `all/takeoff` (refused by `zenoh.commands: safety`), asks `all/land` and waits for the
swarm to be down (`all/status` over Zenoh). Prints one JSON summary.

Usage: python tests/dev/zenoh_flight.py SOCKET ENDPOINT [SECONDS]
"""
import json
import sys
import time
from collections import Counter

import flockd
import zenoh
from api_flight import fly_to_consensus


def query(session, key):
    replies = []
    for r in session.get(key, timeout=5.0):
        if r.ok is not None:
            replies.append(json.loads(r.ok.payload.to_string()))
        else:
            replies.append({"zenoh_error": r.err.payload.to_string()})
    return replies


def main(sock, endpoint, seconds):
    out = {}
    with flockd.Swarm(sock, timeout_s=10) as swarm:
        fly_to_consensus(swarm, out)
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("client"))
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as session:
        counts = Counter()
        first = {}
        last = {}

        def on_sample(s):
            k = str(s.key_expr)
            counts[k] += 1
            first.setdefault(k, time.monotonic())
            last[k] = (time.monotonic(), s.payload.to_string(), str(s.encoding))

        subs = [session.declare_subscriber("**/pose", on_sample),
                session.declare_subscriber("**/status", on_sample)]
        time.sleep(seconds)
        for s in subs:
            s.undeclare()
        out["counts"] = dict(counts)
        out["rate_hz"] = {k: round((counts[k] - 1) / (last[k][0] - first[k]), 1)
                          for k in counts if counts[k] > 1}
        out["pose_cf1"] = json.loads(last["cf1/pose"][1]) if "cf1/pose" in last else None
        out["encoding"] = last["cf1/pose"][2] if "cf1/pose" in last else None
        out["takeoff_reply"] = query(session, "all/takeoff")
        # A wildcard query reaches every queryable: only all/status answers it; no command runs.
        out["wildcard_replies"] = query(session, "**")
        time.sleep(0.5)
        out["state_after_wildcard"] = query(session, "all/status")[0]["status"]["state"]
        t_land = time.monotonic()
        out["land_reply"] = query(session, "all/land")
        states = []
        while time.monotonic() - t_land < 20:
            st = query(session, "all/status")
            state = st[0]["status"]["state"] if st and "status" in st[0] else None
            states.append(state)
            if state == "idle":
                break
            time.sleep(0.2)
        out["landed_after_s"] = round(time.monotonic() - t_land, 2)
        out["states_after_land"] = sorted(set(s for s in states if s))
        out["final"] = query(session, "all/status")[0]["status"]
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], float(sys.argv[3]) if len(sys.argv) > 3 else 2.0)
