"""A Zenoh subscriber (PyPI `eclipse-zenoh`, dev only) on KEY (default `**`) for SECONDS, connected
to ENDPOINT; prints the samples received per key expression as JSON.

Usage: python tests/dev/zenoh_sub.py ENDPOINT [SECONDS] [KEY]
"""
import json
import sys
import time
from collections import Counter

import zenoh


def main(endpoint, seconds, key):
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("client"))
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    counts = Counter()
    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(key, lambda s: counts.update([str(s.key_expr)]))
        time.sleep(seconds)
        sub.undeclare()
    print(json.dumps({"total": sum(counts.values()), "per_key": dict(counts)}))


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 10.0,
         sys.argv[3] if len(sys.argv) > 3 else "**")
