"""Reads a flockd run folder's run.mcap with the PyPI `mcap` package (an independent reader) and
prints, as one JSON object, each channel's topic -> {schema, encoding, messages}, the time span,
and the counts the run folder's other files imply (ticks with t >= 0 from ticks.csv, events from
events.jsonl, firmware_log/*.csv rows with t >= 0), and the last /firmware_log message, so a test
can compare them. Dev only: `tests/dev/pyenv.sh` installs the pinned
reader into target/pyenv.

Usage: python tests/dev/mcap_read.py RUN_DIR
"""
import csv
import json
import sys
from pathlib import Path

from mcap.reader import make_reader


def main() -> None:
    run = Path(sys.argv[1])
    channels = {}
    first = last = None
    last_fwlog = None
    with open(run / "run.mcap", "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            c = channels.setdefault(channel.topic, {
                "schema": schema.name if schema else None,
                "encoding": channel.message_encoding,
                "messages": 0,
                "span_s": None,
            })
            c["messages"] += 1
            t = message.log_time / 1e9
            c["span_s"] = [t, t] if c["span_s"] is None else [min(c["span_s"][0], t), max(c["span_s"][1], t)]
            data = json.loads(message.data)  # every message is valid JSON
            if channel.topic == "/firmware_log":
                last_fwlog = data
            first = message.log_time if first is None else min(first, message.log_time)
            last = message.log_time if last is None else max(last, message.log_time)
    ticks = set()
    with open(run / "ticks.csv") as f:
        for row in csv.DictReader(f):
            if float(row["t_s"]) >= 0.0:
                ticks.add(row["t_s"])
    fwlog_rows = 0
    for path in sorted((run / "firmware_log").glob("*.csv")):
        with open(path) as f:
            fwlog_rows += sum(1 for row in csv.DictReader(f) if float(row["t_s"]) >= 0.0)
    events = sum(1 for line in open(run / "events.jsonl") if line.strip())
    failsafes = sum(1 for line in open(run / "events.jsonl") if '"kind":"failsafe"' in line)
    states = sum(1 for line in open(run / "events.jsonl") if '"kind":"state"' in line)
    print(json.dumps({
        "channels": channels,
        "span_s": [first / 1e9, last / 1e9] if first is not None else None,
        "ticks_from_zero": len(ticks),
        "events": events,
        "failsafes": failsafes,
        "state_events": states,
        "firmware_log_rows_from_zero": fwlog_rows,
        "last_firmware_log": last_fwlog,
    }))


if __name__ == "__main__":
    main()
