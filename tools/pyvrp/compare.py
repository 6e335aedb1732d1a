#!/usr/bin/env python3
"""FORTUNE's planners against PyVRP and a MIP on reduced scenarios.

For each instance (preset, tasks, UAVs, seed): `fortune vrp reduce`, `fortune
vrp export`; PyVRP at 1 s, at 60 s (--long) and at the wall time of each
FORTUNE method's run; the MIP (mip.py) on instances of at most
--mip-max-tasks tasks; `fortune plan --method M` for every method at its
default budget. Every PyVRP and MIP route set is turned into a plan by
`fortune vrp import` and checked by `fortune validate`; every net reward is
FORTUNE's own (`fortune evaluate`). The decoder check feeds the best known
solution's task order (by collection start) to the ES²A decoder.

Writes OUT/results.json (everything measured) and OUT/README.md (tables).

    .venv/bin/python compare.py --methods es2a,ga,pso,disg
    .venv/bin/python compare.py --methods es2a,ga,pso,disg,fortune   # later
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import mip
import solve
import vrp_instance

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

# (preset, tasks, UAVs, seed). Capacity binds where the UAVs cannot serve
# every servable task (marked in the results by PyVRP's best leaving some out).
INSTANCES = [
    ("stress", 20, 2, 1),
    ("stress", 20, 2, 2),
    ("stress", 20, 5, 1),
    ("s1", 20, 5, 2),
    ("stress", 30, 3, 1),
    ("s1", 30, 3, 2),
    ("stress", 40, 3, 1),
    ("stress", 40, 5, 2),
    ("s1", 40, 5, 3),
    ("stress", 40, 10, 4),
    ("stress", 60, 5, 1),
    ("stress", 60, 5, 2),
    ("s1", 60, 5, 3),
    ("stress", 60, 10, 4),
    ("stress", 80, 5, 1),
    ("s3", 80, 10, 2),
    ("stress", 100, 8, 1),
    ("stress", 100, 20, 2),
    ("s3", 100, 10, 3),
    ("stress", 120, 10, 1),
    ("stress", 120, 20, 2),
    ("stress", 150, 10, 1),
    ("stress", 150, 20, 2),
    ("s3", 150, 15, 3),
]
QUICK = [INSTANCES[i] for i in (0, 6, 10, 21)]


def default_fortune():
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    return os.path.join(target, "release", "fortune")


class Fortune:
    def __init__(self, exe):
        self.exe = exe

    def __call__(self, *args, check=True):
        p = subprocess.run([self.exe, *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise RuntimeError(f"fortune {' '.join(map(str, args))}: exit {p.returncode}: {p.stderr.strip()}")
        return p

    def json(self, *args):
        return json.loads(self(*args).stdout)

    def check_plan(self, scenario, plan):
        """R_net of a plan that must pass `fortune validate`."""
        v = self("validate", "--scenario", scenario, "--plan", plan, "--json", check=False)
        if v.returncode != 0:
            raise RuntimeError(f"{plan}: fortune validate exit {v.returncode}: {v.stdout[:500]}")
        ev = self.json("evaluate", "--scenario", scenario, "--plan", plan, "--json")
        return ev["r_net"]


def checked_routes(fx, d, tag, inst_path, scenario, routes, **meta):
    """Import a route set, validate it, return FORTUNE's R_net."""
    sol = os.path.join(d, f"{tag}.solution.json")
    plan = os.path.join(d, f"{tag}.plan.json")
    vrp_instance.write_solution(sol, routes, **meta)
    fx("vrp", "import", inst_path, sol, "--scenario", scenario, "--out", plan)
    return fx.check_plan(scenario, plan)


def pyvrp_run(fx, d, tag, inst, inst_path, scenario, seconds, seed):
    r = solve.run(inst, seconds, seed)
    out = {k: r[k] for k in ("feasible", "reward", "wall_s", "iterations")}
    out["time_limit_s"] = seconds
    if r["feasible"]:
        out["r_net"] = checked_routes(fx, d, tag, inst_path, scenario, r["routes"])
        out["validated"] = True
    else:
        out["r_net"] = 0.0
        out["validated"] = False
    return out, r["routes"]


def run_methods(fx, methods, seeds, sc, d, name, log):
    """`fortune plan` of every method and seed on scenario `sc`, validated."""
    out = {}
    for meth in methods:
        runs = []
        for s in seeds:
            plan = os.path.join(d, f"{name}.{meth}.s{s}.plan.json")
            t = time.perf_counter()
            rep = fx.json("plan", "--scenario", sc, "--method", meth, "--seed", s, "--json", "--out", plan)
            wall = time.perf_counter() - t
            r_net = fx.check_plan(sc, plan)
            runs.append(
                {
                    "seed": s,
                    "r_net": r_net,
                    "runtime_s": rep["runtime_s"],
                    "process_wall_s": wall,
                    "decoder_calls": rep["decoder_calls"],
                    "plans_evaluated": rep.get("plans_evaluated", rep["decoder_calls"]),
                    "threads": rep["threads"],
                }
            )
        out[meth] = runs
        log(f"{meth}: " + ", ".join(f"{r['r_net']:.2f} in {r['runtime_s']:.3f}s" for r in runs))
    return out


def equal_time(fx, d, name, inst, ip, sc, methods):
    """PyVRP at each method's wall time (the planner's search time, seed 0)."""
    out = {}
    for meth, runs in methods.items():
        secs = max(runs[0]["runtime_s"], 0.001)
        out[meth], _ = pyvrp_run(fx, d, f"{name}.pyvrp-eq-{meth}", inst, ip, sc, secs, 0)
    return out


def set_best_known(res):
    """Best known: PyVRP's long run or a proven optimum; any better plan
    that a method found (validated like the rest) raises it. A re-run never
    lowers it: the plans of earlier runs were validated and still exist."""
    cands = [res["pyvrp"]["long"]["r_net"]]
    if res.get("best_known") is not None:
        cands.append(res["best_known"])
    if res["mip"] and res["mip"]["optimal"]:
        cands.append(res["mip"]["r_net"])
    cands += [r["r_net"] for runs in res["methods"].values() for r in runs]
    res["best_known"] = max(cands)
    res["best_known_proven"] = bool(res["mip"] and res["mip"]["optimal"])
    # Left out for lack of UAVs or because windows conflict: the two are not
    # told apart here.
    res["capacity_binds"] = res["best_known"] < res["servable_reward"] - 1e-9


def rerun(fx, args, raw_path, work):
    """Re-run `args.methods` (and PyVRP at their wall time) on every
    instance of an earlier run, keeping its PyVRP long runs, MIP results
    and decoder check; the best known is recomputed with the new plans."""
    with open(raw_path) as f:
        data = json.load(f)
    meta = data["meta"]
    seeds = meta["seeds"]
    t = time.perf_counter()
    for res in data["instances"]:
        name = res["name"]
        log = lambda msg, name=name: print(f"[{name}] {msg}", file=sys.stderr, flush=True)
        sc = os.path.join(work, f"{name}.scenario.json")
        ip = os.path.join(work, f"{name}.instance.json")
        fx("vrp", "reduce", "--preset", res["preset"], "--tasks", res["tasks"], "--uavs", res["uavs"],
           "--seed", res["seed"], "--out", sc)
        fx("vrp", "export", sc, "--out", ip)
        inst = vrp_instance.load(ip)
        new = run_methods(fx, args.methods, seeds, sc, work, name, log)
        res["methods"].update(new)
        res["pyvrp_equal_time"].update(equal_time(fx, work, name, inst, ip, sc, new))
        set_best_known(res)
    for m in args.methods:
        if m not in meta["methods"]:
            meta["methods"].append(m)
    meta.setdefault("reruns", []).append(
        {
            "command": f"tools/pyvrp/compare.py --methods {','.join(args.methods)} --rerun",
            "methods": args.methods,
            "wall_s": time.perf_counter() - t,
            "note": args.note,
        }
    )
    with open(raw_path, "w") as f:
        json.dump(data, f, indent=1)
        f.write("\n")


def run_instance(fx, args, spec, d):
    preset, n, m, seed = spec
    name = f"{preset}-n{n}-m{m}-s{seed}"
    sc = os.path.join(d, f"{name}.scenario.json")
    ip = os.path.join(d, f"{name}.instance.json")
    fx("vrp", "reduce", "--preset", preset, "--tasks", n, "--uavs", m, "--seed", seed, "--out", sc)
    fx("vrp", "export", sc, "--out", ip)
    inst = vrp_instance.load(ip)
    res = {
        "name": name,
        "preset": preset,
        "tasks": n,
        "uavs": m,
        "seed": seed,
        "clients": len(inst["clients"]),
        "unservable": len(inst["unservable"]),
        "servable_reward": sum(c["reward"] for c in inst["clients"]),
    }
    log = lambda msg: print(f"[{name}] {msg}", file=sys.stderr, flush=True)

    res["methods"] = run_methods(fx, args.methods, args.seeds, sc, d, name, log)

    solutions = {}
    res["pyvrp"] = {}
    for label, secs in (("1s", 1.0), ("long", args.long)):
        out, routes = pyvrp_run(fx, d, f"{name}.pyvrp-{label}", inst, ip, sc, secs, 0)
        res["pyvrp"][label] = out
        solutions[f"pyvrp-{label}"] = (out["r_net"], routes)
        log(f"pyvrp {secs}s: {out['r_net']:.2f} feasible={out['feasible']}")
    res["pyvrp_equal_time"] = equal_time(fx, d, name, inst, ip, sc, res["methods"])

    res["mip"] = None
    if n <= args.mip_max_tasks:
        r = mip.run(inst, args.mip_time)
        entry = {k: r[k] for k in ("status", "optimal", "reward", "bound", "gap", "wall_s")}
        if r["routes"]:
            entry["r_net"] = checked_routes(fx, d, f"{name}.mip", ip, sc, r["routes"])
            solutions["mip"] = (entry["r_net"], r["routes"])
        res["mip"] = entry
        log(f"mip: {entry['status']} {entry.get('r_net')} bound {entry['bound']:.2f} in {entry['wall_s']:.1f}s")

    set_best_known(res)

    # Decoder check: the best route set's tasks in collection-start order.
    src = max(solutions, key=lambda k: solutions[k][0])
    best_r, routes = solutions[src]
    res["decoder_check"] = decoder_check(fx, d, name, inst, sc, routes, best_r, src)
    dec = res["decoder_check"]
    log(f"decoder check: {dec['decoded_r_net']:.2f} of {best_r:.2f} ({src})")
    return res


def decoder_check(fx, d, name, inst, sc, routes, best_r, src):
    """Decode the best known plan's task order: by collection start (the
    issue's check), and route by route (each UAV's tasks in its order, the
    UAVs one after another); the better of the two is the headline."""
    starts = vrp_instance.start_slots(inst, routes)
    uav = {c: inst["vehicles"][v]["uav"] for v, cs in routes for c in cs}
    orders = {
        "by_start": sorted(starts, key=lambda c: (starts[c], c)),
        "by_route": [c for _, cs in routes for c in cs],
    }
    out = {"source": src, "optimum_r_net": best_r}
    for label, served in orders.items():
        op = os.path.join(d, f"{name}.order-{label}.json")
        with open(op, "w") as f:
            json.dump(
                {"tasks": [inst["clients"][c]["task"] for c in served], "uavs": [uav[c] for c in served]},
                f,
            )
        dec = fx.json("vrp", "decode", "--scenario", sc, "--order", op, "--json")
        out[label] = {
            "decoded_r_net": dec["r_net"],
            "ratio": dec["r_net"] / best_r if best_r > 0 else 1.0,
            "listed": dec["listed"],
            "listed_completed": dec["listed_completed"],
            # UAVs that share depots are interchangeable: a low count need
            # not mean a different plan.
            "same_uav": dec.get("same_uav"),
            "violations": dec["violations"],
        }
    out.update(out["by_start"])
    out["best_of_both"] = max(out["by_start"]["decoded_r_net"], out["by_route"]["decoded_r_net"])
    return out


def recheck_decoder(fx, raw, work):
    """Re-run the decoder check of a finished run from its work folder."""
    with open(raw) as f:
        data = json.load(f)
    for res in data["instances"]:
        name = res["name"]
        src = res["decoder_check"]["source"]
        ip = os.path.join(work, f"{name}.instance.json")
        inst = vrp_instance.load(ip)
        with open(os.path.join(work, f"{name}.{src}.solution.json")) as f:
            routes = [(r["vehicle"], r["clients"]) for r in json.load(f)["routes"]]
        sc = os.path.join(work, f"{name}.scenario.json")
        res["decoder_check"] = decoder_check(
            fx, work, name, inst, sc, routes, res["decoder_check"]["optimum_r_net"], src
        )
    with open(raw, "w") as f:
        json.dump(data, f, indent=1)
        f.write("\n")


def ratio(x, ref):
    return x / ref if ref > 0 else 1.0


def summarise(results, methods):
    rows = []
    for meth in methods:
        r_def = [
            ratio(statistics.mean(r["r_net"] for r in res["methods"][meth]), res["best_known"])
            for res in results
        ]
        # PyVRP given a few milliseconds may find no feasible solution at all:
        # such instances are left out of the equal-time ratio and counted.
        r_eq = [
            ratio(res["methods"][meth][0]["r_net"], res["pyvrp_equal_time"][meth]["r_net"])
            for res in results
            if res["pyvrp_equal_time"][meth]["feasible"]
        ] or [float("nan")]
        no_pyvrp = sum(1 for res in results if not res["pyvrp_equal_time"][meth]["feasible"])
        t = [res["methods"][meth][0]["runtime_s"] for res in results]
        rows.append(
            {
                "method": meth,
                "vs_best_mean": statistics.mean(r_def),
                "vs_best_worst": min(r_def),
                "vs_pyvrp_equal_time_mean": statistics.mean(r_eq),
                "vs_pyvrp_equal_time_worst": min(r_eq),
                "pyvrp_infeasible_at_equal_time": no_pyvrp,
                "mean_runtime_s": statistics.mean(t),
            }
        )
    for label in ("1s", "long"):
        r = [ratio(res["pyvrp"][label]["r_net"], res["best_known"]) for res in results]
        rows.append(
            {
                "method": f"pyvrp-{label}",
                "vs_best_mean": statistics.mean(r),
                "vs_best_worst": min(r),
            }
        )
    return rows


def subsets(results):
    return {
        "all": results,
        "the best known plan leaves tasks out (capacity or window conflicts)": [
            r for r in results if r["capacity_binds"]
        ],
        "the best known plan serves every task": [r for r in results if not r["capacity_binds"]],
    }


def write_readme(path, meta, results, methods):
    L = []
    L.append("# FORTUNE planners vs PyVRP and a MIP on reduced scenarios\n")
    L.append(
        "Written by `tools/pyvrp/compare.py` (see tools/pyvrp/README.md for the reduction). "
        "Every PyVRP and MIP route set was imported with `fortune vrp import` and passed "
        "`fortune validate`; every figure is FORTUNE's own R_net (`fortune evaluate`).\n"
    )
    L.append(
        f"Machine: {meta['machine']}; {meta['cpus']} CPUs; methods at their default budget, "
        f"seeds {meta['seeds']}; PyVRP {meta['pyvrp']} single-threaded, seed 0; MIP: HiGHS "
        f"{meta['highs']}, {meta['mip_time_s']} s limit on instances of <= {meta['mip_max_tasks']} "
        f"tasks. Command: `{meta['command']}`. Run took {meta['wall_s']/60:.1f} min"
        + (f", {meta['note']}" if meta.get("note") else "")
        + ".\n"
    )
    for r in meta.get("reruns", []):
        L.append(
            f"Re-run of {', '.join(r['methods'])} (`{r['command']}`, {r['wall_s']/60:.1f} min"
            + (f"; {r['note']}" if r.get("note") else "")
            + "): their rows and their equal-time PyVRP runs are from it, and its plans count "
            "towards the best known (which a re-run never lowers); the PyVRP long runs, the MIP "
            "and the decoder check are the first run's; a later re-run of the same method replaces "
            "its rows.\n"
        )
    L.append(
        "Best known = the best of PyVRP at "
        f"{meta['long_s']:g} s, the MIP's proven optimum, and any validated plan a method "
        "found. *Default budget*: method's R_net (mean over seeds) / best known. *Equal wall "
        "time*: method's R_net (seed 0) / PyVRP's given the planner's own search time "
        "(`runtime_s`) as its limit.\n"
    )
    for label, sub in subsets(results).items():
        if not sub:
            continue
        L.append(f"\n## {label} ({len(sub)} instances)\n")
        L.append(
            "| method | default budget: mean | worst | equal wall time vs PyVRP: mean | worst | PyVRP infeasible | mean runtime s |"
        )
        L.append("|---|---|---|---|---|---|---|")
        for r in summarise(sub, methods):
            if "vs_pyvrp_equal_time_mean" in r:
                L.append(
                    f"| {r['method']} | {100*r['vs_best_mean']:.1f} % | {100*r['vs_best_worst']:.1f} % | "
                    f"{100*r['vs_pyvrp_equal_time_mean']:.1f} % | {100*r['vs_pyvrp_equal_time_worst']:.1f} % | "
                    f"{r['pyvrp_infeasible_at_equal_time']} | {r['mean_runtime_s']:.3f} |"
                )
            else:
                L.append(
                    f"| {r['method']} | {100*r['vs_best_mean']:.1f} % | {100*r['vs_best_worst']:.1f} % | | | | |"
                )
    dc = [r["decoder_check"] for r in results]
    reached = sum(
        1
        for r in results
        if max(x["r_net"] for runs in r["methods"].values() for x in runs) >= r["best_known"] - 1e-6
    )
    L.append("\n## Decoder check: does the ES²A decoder reach the best known plan?\n")
    L.append(
        "The best known route set's tasks fed to the ES²A decoder as a priority vector (`fortune "
        "vrp decode`; unlisted tasks after them by index), in two orders: by the slot their "
        "collection starts (the issue's check) and route by route (each UAV's tasks in its order, "
        "one UAV after the other).\n"
    )
    L.append("| order | decodes to the best known | mean | worst | listed tasks completed |")
    L.append("|---|---|---|---|---|")
    for label in ("by_start", "by_route"):
        xs = [c[label] for c in dc if label in c]
        if not xs:
            continue
        exact = sum(1 for c, x in zip(dc, xs) if x["decoded_r_net"] >= c["optimum_r_net"] - 1e-6)
        L.append(
            f"| {label.replace('_', ' ')} | {exact} of {len(xs)} | {100*statistics.mean(x['ratio'] for x in xs):.1f} % | "
            f"{100*min(x['ratio'] for x in xs):.1f} % | {sum(x['listed_completed'] for x in xs)} of "
            f"{sum(x['listed'] for x in xs)} |"
        )
    L.append(
        f"\nFor comparison, some method's plan (some seed) reaches the best known R_net on {reached} "
        f"of {len(results)} instances: other priority vectors do decode to it there.\n"
    )
    L.append("\n## Per instance\n")
    head = "| instance | clients (unservable) | binds | best known | MIP | PyVRP 1 s | PyVRP long | decoder |"
    L.append(head + "".join(f" {m} |" for m in methods))
    L.append("|---" * (8 + len(methods)) + "|")
    for r in results:
        mipc = "–"
        if r["mip"]:
            mipc = f"{r['mip'].get('r_net', float('nan')):.2f} {'opt' if r['mip']['optimal'] else r['mip']['status']}"
        cells = [
            r["name"],
            f"{r['clients']} ({r['unservable']})",
            "yes" if r["capacity_binds"] else "no",
            f"{r['best_known']:.2f}",
            mipc,
            f"{r['pyvrp']['1s']['r_net']:.2f}",
            f"{r['pyvrp']['long']['r_net']:.2f}",
            f"{r['decoder_check']['decoded_r_net']:.2f}",
        ]
        for m in methods:
            runs = r["methods"][m]
            cells.append(
                f"{statistics.mean(x['r_net'] for x in runs):.2f} ({runs[0]['runtime_s']:.2f} s; "
                f"PyVRP {r['pyvrp_equal_time'][m]['r_net']:.2f})"
            )
        L.append("| " + " | ".join(cells) + " |")
    L.append(
        "\nMethod cells: R_net (seed 0 search time; PyVRP's R_net at that time limit). "
        "`binds`: the best known plan leaves tasks out (too few UAVs, or windows that no set "
        "of routes can all meet).\n"
    )
    with open(path, "w") as f:
        f.write("\n".join(L) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fortune", default=default_fortune(), help="fortune binary")
    ap.add_argument("--methods", default="es2a,ga,pso,disg", help="comma-separated `fortune plan` methods")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds of the methods")
    ap.add_argument("--long", type=float, default=60.0, help="PyVRP's long run, s")
    ap.add_argument("--mip-time", type=float, default=60.0)
    ap.add_argument("--mip-max-tasks", type=int, default=60)
    ap.add_argument("--quick", action="store_true", help="4 instances only (a smoke run)")
    ap.add_argument("--only", help="comma-separated instance names (preset-nN-mM-sS)")
    ap.add_argument("--out", default=os.path.join(ROOT, "results", "pyvrp"))
    ap.add_argument("--work", help="folder for scenarios, instances and plans (default: a temp dir)")
    ap.add_argument("--recheck-decoder", metavar="WORK", help="re-run the decoder check of OUT/results.json from its work folder")
    ap.add_argument("--report", action="store_true", help="only rewrite README.md and the summary from OUT/results.json")
    ap.add_argument("--note", help="a line on the machine's load or the binary, kept with a --rerun")
    ap.add_argument("--rerun", action="store_true",
                    help="re-run --methods (and PyVRP at their wall time) on OUT/results.json's instances, "
                    "keeping its PyVRP long runs and MIP results")
    args = ap.parse_args()
    if args.recheck_decoder:
        recheck_decoder(Fortune(args.fortune), os.path.join(args.out, "results.json"), args.recheck_decoder)
    if args.report or args.recheck_decoder:
        report(os.path.join(args.out, "results.json"), args.out)
        return
    args.methods = [m for m in args.methods.split(",") if m]
    args.seeds = [int(s) for s in args.seeds.split(",") if s]
    if not os.path.exists(args.fortune):
        raise SystemExit(f"{args.fortune}: no fortune binary (cargo build --release --workspace --bins)")
    fx = Fortune(args.fortune)
    raw = os.path.join(args.out, "results.json")
    if args.rerun:
        work = args.work or tempfile.mkdtemp(prefix="fortune-pyvrp-")
        os.makedirs(work, exist_ok=True)
        rerun(fx, args, raw, work)
        report(raw, args.out)
        return
    specs = QUICK if args.quick else INSTANCES
    if args.only:
        want = set(args.only.split(","))
        specs = [s for s in INSTANCES if f"{s[0]}-n{s[1]}-m{s[2]}-s{s[3]}" in want]
    work = args.work or tempfile.mkdtemp(prefix="fortune-pyvrp-")
    os.makedirs(work, exist_ok=True)
    print(f"work dir {work}", file=sys.stderr)
    os.makedirs(args.out, exist_ok=True)
    raw = os.path.join(args.out, "results.json")
    from importlib.metadata import version

    meta = {
        "command": "tools/pyvrp/compare.py " + " ".join(sys.argv[1:]),
        "methods": args.methods,
        "seeds": args.seeds,
        "long_s": args.long,
        "mip_time_s": args.mip_time,
        "mip_max_tasks": args.mip_max_tasks,
        "pyvrp": version("pyvrp"),
        "highs": version("highspy"),
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
    }
    t = time.perf_counter()
    results = []
    for s in specs:
        results.append(run_instance(fx, args, s, work))
        meta["wall_s"] = time.perf_counter() - t
        # Saved after every instance: a long run that stops keeps its data,
        # and --report rewrites the tables from it.
        with open(raw, "w") as f:
            json.dump({"meta": meta, "instances": results}, f, indent=1)
            f.write("\n")
    report(raw, args.out)


def report(raw, out):
    with open(raw) as f:
        data = json.load(f)
    meta, results = data["meta"], data["instances"]
    methods = meta["methods"]
    data["summary"] = {k: summarise(v, methods) for k, v in subsets(results).items() if v}
    with open(raw, "w") as f:
        json.dump(data, f, indent=1)
        f.write("\n")
    write_readme(os.path.join(out, "README.md"), meta, results, methods)
    print(f"wrote {out}/results.json and README.md", file=sys.stderr)


if __name__ == "__main__":
    main()
