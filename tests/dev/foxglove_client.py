"""An independent Foxglove WebSocket client (PyPI `websockets`, dev only) for flockd's live view:
connects to ws://ADDR with the `foxglove.websocket.v1` subprotocol, checks serverInfo and
advertise, subscribes to TOPIC, counts the message frames (opcode 1, subscription id u32 LE, log
time u64 LE ns, JSON payload) over SECONDS after the first one, and prints one JSON object:
channels advertised, messages, rate over the span of their log times and over wall time, the last
payload.

Usage: python tests/dev/foxglove_client.py ADDR [TOPIC|*] [SECONDS]
"""
import asyncio
import json
import struct
import sys
import time

import websockets


async def main(addr: str, topic: str, seconds: float) -> None:
    async with websockets.connect(f"ws://{addr}", subprotocols=["foxglove.websocket.v1"],
                                  max_size=None) as ws:
        assert ws.subprotocol == "foxglove.websocket.v1", ws.subprotocol
        info = json.loads(await ws.recv())
        assert info["op"] == "serverInfo", info
        adv = json.loads(await ws.recv())
        assert adv["op"] == "advertise", adv
        chans = {c["topic"]: c for c in adv["channels"]}
        # TOPIC "*": every channel (subscription ids 42, 43, ...), counted together.
        picked = list(chans.values()) if topic == "*" else [chans[topic]]
        ch = picked[0]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 42 + k, "channelId": c["id"]} for k, c in enumerate(picked)]}))
        times, last, t_end, wall0 = [], None, None, None
        while t_end is None or time.monotonic() < t_end:
            msg = await asyncio.wait_for(ws.recv(), timeout=10)
            if isinstance(msg, str):
                continue
            op, sub, t_ns = struct.unpack_from("<BIQ", msg, 0)
            assert op == 1 and 42 <= sub < 42 + len(picked), (op, sub)
            last = json.loads(msg[13:])
            if t_end is None:
                wall0 = time.monotonic()
                t_end = wall0 + seconds
            times.append(t_ns)
        wall = time.monotonic() - wall0
        span = (times[-1] - times[0]) / 1e9 if len(times) > 1 else 0.0
        print(json.dumps({
            "server": info["name"],
            "topics": sorted(chans),
            "schema": ch["schemaName"],
            "messages": len(times),
            "rate_hz_log_time": (len(times) - 1) / span if span > 0 else 0.0,
            "rate_hz_wall": len(times) / wall if wall > 0 else 0.0,
            "last": last,
        }))


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "/tf",
                     float(sys.argv[3]) if len(sys.argv) > 3 else 3.0))
