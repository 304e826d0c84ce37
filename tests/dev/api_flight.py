"""Flies a running flockd daemon with the Python API (`pip install ./python`): take off, hover,
consensus for a few seconds (slot errors read from the status stream), a new formation (cf3's
slot moved; one too close to cf1 refused with the reason), a go-to outside the
flight volume (refused, with the reason), a go-to of cf1 0.3 m up over 2 s (flown), cf2 landed
alone (the others fly on), land, quit. Prints one JSON summary.

Usage: python tests/dev/api_flight.py SOCKET
"""
import json
import sys
import time

import flockd


def fly_to_consensus(swarm, out):
    """From idle on the ground to consensus; take-off attempts (and refusals) into `out`."""
    swarm.wait_for("idle", timeout_s=30)
    # Every Crazyflie connected, tracked and ready to fly (the take-off's preflight needs it);
    # a take-off refused in the moment a supervisor passes between states is tried again.
    for attempt in range(1, 4):
        swarm.wait_ready(timeout_s=20)
        swarm.takeoff()
        try:
            swarm.wait_for("taking_off", timeout_s=2)
            break
        except flockd.FlockdError as e:
            out.setdefault("takeoff_retries", []).append(str(e))
            time.sleep(0.5)
    out["takeoff_attempts"] = attempt
    swarm.wait_for("hover", timeout_s=20)
    swarm.consensus()
    swarm.wait_for("consensus", timeout_s=5)


def main(path):
    out = {}
    with flockd.Swarm(path, timeout_s=10) as swarm:
        out["server_version"] = swarm.server_version
        out["ops"] = swarm.ops
        fly_to_consensus(swarm, out)
        errs = []
        t_end = time.monotonic() + 3.0
        for s in swarm.states(rate_hz=10):
            errs.append(max(u["slot_err_m"] or 0.0 for u in s["uavs"]))
            if time.monotonic() > t_end:
                break
        out["updates"] = len(errs)
        # A new formation: cf3's slot 0.4 m further out in y; one too close to cf1 is refused.
        try:
            swarm.formation({"cf3": [-0.5, 0.4]})
            out["formation_too_close"] = "accepted"
        except flockd.FlockdError as e:
            out["formation_too_close"] = "refused: " + e.reason
        swarm.formation({"cf3": [-0.5, -0.9]})
        time.sleep(8.0)
        cf3 = next(u for u in swarm.status()["uavs"] if u["name"] == "cf3")
        out["cf3_after_formation"] = {"pos_m": [round(v, 3) for v in cf3["pos_m"]],
                                      "offset_m": cf3["offset_m"], "slot_err_m": cf3["slot_err_m"]}
        out["max_slot_err_m_last"] = errs[-1]
        out["z_m"] = [round(u["pos_m"][2], 3) for u in swarm.status()["uavs"]]
        # A go-to outside the flight volume is refused with the reason; one 0.3 m up is flown.
        try:
            swarm.goto("cf1", [5.0, 0.0, 1.0], 10.0)
            out["goto_outside"] = "accepted"
        except flockd.FlockdError as e:
            out["goto_outside"] = "refused: " + e.reason
        cf1 = next(u for u in swarm.status()["uavs"] if u["name"] == "cf1")
        target = [cf1["pos_m"][0], cf1["pos_m"][1], cf1["pos_m"][2] + 0.3]
        swarm.goto("cf1", target, 2.0)
        out["goto"] = "accepted"
        time.sleep(0.5)
        out["cf1_state_during_goto"] = next(u["state"] for u in swarm.status()["uavs"] if u["name"] == "cf1")
        time.sleep(3.0)
        s = swarm.status()
        out["goto_target_m"] = [round(v, 3) for v in target]
        out["z_after_goto_m"] = {u["name"]: round(u["pos_m"][2], 3) for u in s["uavs"]}
        # cf2 lands alone (its onboard commander), the others fly on.
        try:
            swarm.land(uav="cf9")
            out["land_cf9"] = "accepted"
        except flockd.FlockdError as e:
            out["land_cf9"] = "refused: " + e.reason
        swarm.land(uav="cf2")
        out["land_cf2"] = "accepted"
        time.sleep(7.0)
        s = swarm.status()
        out["after_land_cf2"] = {"state": s["state"],
                                 "z_m": {u["name"]: round(u["pos_m"][2], 3) for u in s["uavs"]},
                                 "uav_states": {u["name"]: u["state"] for u in s["uavs"]}}
        swarm.land()
        swarm.wait_for("idle", timeout_s=20)
        out["final_state"] = swarm.status()["state"]
        swarm.quit()
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
