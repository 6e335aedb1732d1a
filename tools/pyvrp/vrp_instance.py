"""Read a `fortune vrp export` instance (schema fortune-pcvrptw) and write
solutions in the format `fortune vrp import` reads.

Locations are the depots followed by the clients; times are ticks
(`ticks_per_slot` per slot); every travel time is a whole number of slots.
"""

import json


def load(path):
    with open(path) as f:
        inst = json.load(f)
    if inst.get("schema") != "fortune-pcvrptw" or inst.get("version") != 1:
        raise SystemExit(f"{path}: not a fortune-pcvrptw v1 instance")
    return inst


def write_solution(path, routes, **meta):
    """routes: list of (vehicle index, [client index, ...]) in visiting order."""
    out = {
        "routes": [{"vehicle": v, "clients": list(cs)} for v, cs in routes if cs],
        **meta,
    }
    with open(path, "w") as f:
        json.dump(out, f)
        f.write("\n")


def route_reward(inst, routes):
    return sum(inst["clients"][c]["reward"] for _, cs in routes for c in cs)


def start_slots(inst, routes):
    """Slot at which each served client's collection starts, on the earliest
    schedule (the one `fortune vrp import` builds): {client: slot}."""
    tick = inst["ticks_per_slot"]
    dur = inst["duration"]
    nd = len(inst["depots"])
    out = {}
    for v, cs in routes:
        veh = inst["vehicles"][v]
        here = veh["start_depot"]
        t = None
        for c in cs:
            cl = inst["clients"][c]
            loc = nd + c
            d = dur[here][loc]
            if t is None:
                # Take-off is timed to arrive as the window opens.
                arrive = max(inst["t0"] + d, cl["tw_early"])
            else:
                arrive = t + d
            first = max(arrive, cl["tw_early"])
            out[c] = first // tick
            t = first + cl["service"]
            here = loc
    return out
