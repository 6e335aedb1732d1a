#!/usr/bin/env python3
"""Solve a `fortune vrp export` instance with PyVRP: prize-collecting (every
client optional, prize = reward × prize_scale), one vehicle type per UAV
(its own start and end depot), time windows on the start of collection,
take-off no earlier than t0, landing by T.

    solve.py instance.json --time 1 --seed 0 --out solution.json

Travel has no cost (R_net is the prizes only), unless --distance-cost is
given: then each slot of travel costs that many prize units, a tie-break
that must stay below the smallest prize difference to keep the optimum.
"""

import argparse
import json
import sys
import time

import numpy as np
from pyvrp import Client, Depot, Location, ProblemData, VehicleType, solve
from pyvrp.stop import MaxRuntime

import vrp_instance


def problem_data(inst, distance_cost=0):
    tick = inst["ticks_per_slot"]
    depots = inst["depots"]
    clients = inst["clients"]
    locations = [Location(x=d["x"], y=d["y"]) for d in depots] + [
        Location(x=c["x"], y=c["y"]) for c in clients
    ]
    dur = np.asarray(inst["duration"], dtype=np.int64)
    # Distance in slots: only used for the optional tie-break.
    dist = dur // tick
    pv_depots = [Depot(location=i) for i in range(len(depots))]
    pv_clients = [
        Client(
            location=len(depots) + k,
            service_duration=c["service"],
            tw_early=c["tw_early"],
            tw_late=c["tw_late"],
            prize=c["prize"],
            required=False,
        )
        for k, c in enumerate(clients)
    ]
    vtypes = [
        VehicleType(
            num_available=1,
            start_depot=v["start_depot"],
            end_depot=v["end_depot"],
            tw_early=inst["t0"],
            tw_late=inst["horizon"],
            unit_distance_cost=distance_cost,
            unit_duration_cost=0,
        )
        for v in inst["vehicles"]
    ]
    return ProblemData(locations, pv_clients, pv_depots, vtypes, [dist], [dur])


def routes_of(sol):
    """[(vehicle, [client index, ...])] in visiting order."""
    return [(r.vehicle_type(), [a.idx for a in r if a.is_client()]) for r in sol.routes()]


def run(inst, seconds, seed, distance_cost=0):
    data = problem_data(inst, distance_cost)
    t = time.perf_counter()
    res = solve(data, stop=MaxRuntime(seconds), seed=seed, display=False, collect_stats=False)
    wall = time.perf_counter() - t
    sol = res.best
    routes = routes_of(sol)
    return {
        "routes": routes,
        "feasible": bool(sol.is_feasible()),
        "reward": vrp_instance.route_reward(inst, routes),
        "prizes": int(sol.prizes()),
        "wall_s": wall,
        "iterations": int(res.num_iterations),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("instance")
    ap.add_argument("--time", type=float, default=1.0, help="wall-time limit, s")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--distance-cost", type=int, default=0)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    inst = vrp_instance.load(a.instance)
    r = run(inst, a.time, a.seed, a.distance_cost)
    vrp_instance.write_solution(
        a.out,
        r["routes"],
        solver="pyvrp",
        time_limit_s=a.time,
        seed=a.seed,
        feasible=r["feasible"],
        reward=r["reward"],
        wall_s=r["wall_s"],
    )
    json.dump({k: v for k, v in r.items() if k != "routes"}, sys.stdout)
    print()
    return 0 if r["feasible"] else 1


if __name__ == "__main__":
    sys.exit(main())
