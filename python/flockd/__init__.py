"""Python client for a running flockd daemon (`flockd run` or `flockd sim --realtime`), over its
control socket's JSON-lines protocol, version 1 (README, "Python API"). Standard library only.

    import flockd
    swarm = flockd.Swarm()            # the daemon's default socket, or Swarm("/path/flockd.sock")
    swarm.takeoff()
    swarm.wait_for("hover")
    swarm.consensus()
    for status in swarm.states(rate_hz=10):
        print(status["state"], [u["slot_err_m"] for u in status["uavs"]])
        break
    swarm.land()

Every refusal of the daemon is raised as FlockdError carrying the daemon's reason.
"""
import json
import os
import socket
import tempfile
import time

__all__ = ["Swarm", "FlockdError", "default_socket_path", "PROTOCOL_VERSION"]

PROTOCOL_VERSION = 1


class FlockdError(Exception):
    """The daemon refused a request (or could not be reached); `reason` is its words."""

    def __init__(self, reason):
        super().__init__(reason)
        self.reason = reason


def default_socket_path():
    """Where `flockd run` listens by default: $XDG_RUNTIME_DIR/flockd.sock, else flockd.sock in
    a private $TMPDIR/flockd-<uid>/."""
    run = os.environ.get("XDG_RUNTIME_DIR")
    if run:
        return os.path.join(run, "flockd.sock")
    return os.path.join(tempfile.gettempdir(), "flockd-%d" % os.getuid(), "flockd.sock")


class Swarm:
    """A connection to one daemon. Each call is one request and its reply."""

    def __init__(self, socket_path=None, timeout_s=5.0):
        self.socket_path = socket_path or default_socket_path()
        self.timeout_s = timeout_s
        self._next_id = 0
        self._sock = None
        self._buf = b""
        self._connect()
        hello = self._call("hello")
        self.server_version = hello.get("version")
        self.ops = hello.get("ops", [])

    def _connect(self):
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.settimeout(self.timeout_s)
        try:
            s.connect(self.socket_path)
        except OSError as e:
            s.close()
            raise FlockdError("no flockd daemon is listening on %s (%s): start `flockd run CONFIG`"
                              % (self.socket_path, e)) from None
        self._sock = s

    def close(self):
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _line(self):
        while b"\n" not in self._buf:
            chunk = self._sock.recv(65536)
            if not chunk:
                raise FlockdError("the daemon closed the connection")
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return json.loads(line)

    def _call(self, op, **args):
        self._next_id += 1
        req = dict(v=PROTOCOL_VERSION, id=self._next_id, op=op, **args)
        self._sock.sendall((json.dumps(req) + "\n").encode())
        reply = self._line()
        if reply.get("id") != self._next_id:
            raise FlockdError("reply out of order: %r" % (reply,))
        if not reply.get("ok"):
            raise FlockdError(reply.get("error", "refused"))
        return reply

    # The operator's commands (the keys t, l, e, k, c, w, q, r, a).
    def takeoff(self):
        self._call("takeoff")

    def land(self, uav=None):
        """Land the swarm; with `uav` (a name), that Crazyflie alone: it is handed to its
        onboard high-level commander, which lands it where it is, and the others fly on."""
        if uav is None:
            self._call("land")
        else:
            self._call("land", uav=uav)

    def emergency_land(self):
        self._call("emergency_land")

    def kill(self):
        self._call("kill")

    def consensus(self):
        self._call("consensus")

    def waypoint(self):
        self._call("waypoint")

    def quit(self):
        """Land (if flying), then stop the daemon."""
        self._call("quit")

    def reset(self):
        self._call("reset")

    def ack(self):
        """Acknowledge the failsafes shown."""
        self._call("ack")

    def goto(self, uav, xyz, duration_s):
        """Fly one UAV (by name) to xyz (m, world frame) over duration_s on a smooth ramp; it
        leaves the formation until the swarm's state next changes (land, a task switch), then
        rejoins. Refused (FlockdError with the reason) outside the flight volume, below 0.2 m,
        faster than 1 m/s, or unless the swarm hovers, tracks waypoints or is in consensus."""
        self._call("goto", uav=uav, pos_m=list(xyz), duration_s=duration_s)

    def formation(self, offsets):
        """New formation offsets {name: [x, y]} (m, from the leader) for any of the robots; the
        slots move at once (the consensus flies them there). Refused (FlockdError with the
        reason) if a slot would leave the flight volume or come within 0.3 m of another."""
        self._call("formation", offsets=offsets)

    def status(self):
        """The status view as a dict: t_s, state, script, uavs[...], failsafes, run_dir, ..."""
        return self._call("status")["status"]

    def states(self, rate_hz=10.0):
        """Iterate status updates (dicts) at rate_hz, on a connection of their own."""
        sub = Swarm(self.socket_path, self.timeout_s)
        try:
            sub._call("subscribe", rate_hz=rate_hz)
            while True:
                msg = sub._line()
                if msg.get("event") == "status":
                    yield msg["status"]
        finally:
            sub.close()

    def wait_ready(self, timeout_s=30.0):
        """Wait until every Crazyflie is connected, tracked by the mocap and its supervisor lets
        it fly (ready: the take-off arms it, or armed; unknown when it sends no telemetry);
        returns the status."""
        end = time.monotonic() + timeout_s
        last = None
        while time.monotonic() < end:
            last = self.status()
            if all(u["link_ok"] and u["data"] == "fresh" and u["supervisor"] in ("ready", "armed", "-")
                   for u in last["uavs"]):
                return last
            time.sleep(0.05)
        raise FlockdError("the swarm is not ready after %.0f s: %s" % (timeout_s, [
            "%s: link %s, mocap %s, supervisor %s" % (u["name"], "ok" if u["link_ok"] else "down",
                                                      u["data"], u["supervisor"])
            for u in (last or {}).get("uavs", [])]))

    def wait_for(self, state, timeout_s=30.0):
        """Wait until the swarm's state is `state`; returns the status; FlockdError on timeout
        (with the last state and failsafes)."""
        end = time.monotonic() + timeout_s
        last = None
        while time.monotonic() < end:
            last = self.status()
            if last["state"] == state:
                return last
            time.sleep(0.05)
        raise FlockdError("state %s not reached in %.0f s (state %s; failsafes: %s; refusal: %s)"
                          % (state, timeout_s, last and last["state"],
                             last and [f["message"] for f in last["failsafes"]],
                             last and last["last_refusal"]))
