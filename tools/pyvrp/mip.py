#!/usr/bin/env python3
"""Prove the optimum of a small `fortune vrp export` instance with HiGHS.

    mip.py instance.json --time 60 --out solution.json

An arc formulation in slot units: y_i (task i served), x_ij (j right after
i), per depot pair k (vehicles with the same start and end depot are
interchangeable) arcs from its start and to its end; T_i the slot
collection starts, with big-M precedence T_j >= T_i + service_i + d_ij
(every service lasts >= 1 slot, so this also forbids subtours); a label
L_i = k carried along the arcs keeps a path from start depot k to end
depot k. Arcs that no schedule can use are left out, and each big-M is the
smallest that is valid for its arc.

Prints status (optimal or time limit), objective (reward), bound and gap.
"""

import argparse
import json
import sys
import time

import highspy

import vrp_instance


def build(inst):
    tick = inst["ticks_per_slot"]
    nd = len(inst["depots"])
    cl = inst["clients"]
    n = len(cl)
    dur = inst["duration"]
    unreach = inst["unreachable"]
    t0, H = inst["t0"] // tick, inst["horizon"] // tick
    a = [c["tw_early"] // tick for c in cl]
    b = [c["tw_late"] // tick for c in cl]
    s = [c["service"] // tick for c in cl]

    def d(i, j):  # location indices
        v = dur[i][j]
        return None if v >= unreach else v // tick

    types = {}
    for vi, v in enumerate(inst["vehicles"]):
        types.setdefault((v["start_depot"], v["end_depot"]), []).append(vi)
    types = list(types.items())
    K = len(types)

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    y = [h.addBinary(obj=c["reward"]) for c in cl]
    T = [h.addVariable(lb=a[i], ub=b[i]) for i in range(n)]
    L = [h.addVariable(lb=0, ub=K - 1) for _ in range(n)] if K > 1 else None
    inn = [[] for _ in range(n)]
    out = [[] for _ in range(n)]
    x = {}
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            dij = d(nd + i, nd + j)
            if dij is None or a[i] + s[i] + dij > b[j]:
                continue
            v = h.addBinary()
            x[i, j] = v
            out[i].append(v)
            inn[j].append(v)
            m = b[i] + s[i] + dij - a[j]
            if m > 0:
                h.addConstr(T[j] - T[i] - m * v >= s[i] + dij - m)
            if L is not None:
                h.addConstr(L[j] - L[i] + (K - 1) * v <= K - 1)
                h.addConstr(L[i] - L[j] + (K - 1) * v <= K - 1)
    xs, xe = {}, {}
    for k, ((sd, ed), vehicles) in enumerate(types):
        starts, ends = [], []
        for j in range(n):
            dj = d(sd, nd + j)
            if dj is not None and t0 + dj <= b[j]:
                v = h.addBinary()
                xs[k, j] = v
                starts.append(v)
                inn[j].append(v)
                m = t0 + dj - a[j]
                if m > 0:
                    h.addConstr(T[j] - m * v >= 0)
                if L is not None:
                    h.addConstr(L[j] + (K - 1) * v <= K - 1 + k)
                    h.addConstr(-L[j] + (K - 1) * v <= K - 1 - k)
            di = d(nd + j, ed)
            if di is not None and a[j] + s[j] + di <= H:
                v = h.addBinary()
                xe[k, j] = v
                ends.append(v)
                out[j].append(v)
                m = b[j] + s[j] + di - H
                if m > 0:
                    h.addConstr(T[j] + m * v <= H - s[j] - di + m)
                if L is not None:
                    h.addConstr(L[j] + (K - 1) * v <= K - 1 + k)
                    h.addConstr(-L[j] + (K - 1) * v <= K - 1 - k)
        if starts:
            h.addConstr(sum(starts) <= len(vehicles))
            h.addConstr(sum(starts) - (sum(ends) if ends else 0) == 0)
    for i in range(n):
        h.addConstr((sum(inn[i]) if inn[i] else 0) - y[i] == 0)
        h.addConstr((sum(out[i]) if out[i] else 0) - y[i] == 0)
    h.changeObjectiveSense(highspy.ObjSense.kMaximize)
    return h, types, x, xs, y


def routes_from(h, types, x, xs, n):
    val = h.getSolution().col_value

    def on(v):
        return val[v.index] > 0.5

    succ = {i: j for (i, j), v in x.items() if on(v)}
    routes = []
    for k, (_, vehicles) in enumerate(types):
        firsts = [j for (kk, j), v in xs.items() if kk == k and on(v)]
        for vi, j in zip(vehicles, firsts):
            seq = [j]
            while seq[-1] in succ and len(seq) <= n:
                seq.append(succ[seq[-1]])
            routes.append((vi, seq))
    return routes


def run(inst, seconds):
    t = time.perf_counter()
    h, types, x, xs, y = build(inst)
    h.setOptionValue("time_limit", float(seconds))
    h.setOptionValue("mip_rel_gap", 1e-9)
    h.setOptionValue("threads", 1)
    h.run()
    wall = time.perf_counter() - t
    status = h.getModelStatus()
    info = h.getInfo()
    optimal = status == highspy.HighsModelStatus.kOptimal
    has_sol = info.primal_solution_status == 2
    routes = routes_from(h, types, x, xs, len(inst["clients"])) if has_sol else []
    return {
        "status": h.modelStatusToString(status),
        "optimal": bool(optimal),
        "reward": vrp_instance.route_reward(inst, routes) if has_sol else None,
        "objective": info.objective_function_value if has_sol else None,
        "bound": info.mip_dual_bound,
        "gap": info.mip_gap,
        "wall_s": wall,
        "routes": routes,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("instance")
    ap.add_argument("--time", type=float, default=60.0)
    ap.add_argument("--out")
    a = ap.parse_args()
    inst = vrp_instance.load(a.instance)
    r = run(inst, a.time)
    if a.out and r["routes"]:
        vrp_instance.write_solution(
            a.out, r["routes"], solver="highs", optimal=r["optimal"], reward=r["reward"]
        )
    json.dump({k: v for k, v in r.items() if k != "routes"}, sys.stdout)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
