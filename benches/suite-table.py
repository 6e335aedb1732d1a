#!/usr/bin/env python3
"""The README's latency table, made from one run of benches/run-suite.sh.

    benches/suite-table.py [SUITE.json] [--readme README.md]

Prints the markdown table (machine and load stated above it). With
--readme, replaces the text between the markers
<!-- suite-table:begin --> and <!-- suite-table:end --> in that file.
A part the suite did not measure shows as "not measured", never as a
figure. Exit codes: 0 ok, 2 bad arguments or unreadable input.
"""
import json
import sys

BEGIN, END = "<!-- suite-table:begin -->", "<!-- suite-table:end -->"


def fmt_us(v):
    if v is None:
        return "–"
    if v >= 1000:
        return "%.2f ms" % (v / 1000)
    return "%.1f µs" % v if v >= 10 else "%.2f µs" % v


def verdict(ok):
    return "met" if ok else "**missed**"


def table(s):
    m = s.get("machine") or {}
    load = m.get("load_average_at_start"), m.get("load_average_at_end")
    lines = [
        "Suite run %s on %s CPUs (%s), kernel %s; load average %s at the start, %s at the end."
        % (
            s.get("date"),
            m.get("nproc"),
            m.get("cpu_model"),
            m.get("kernel"),
            ", ".join("%.2f" % x for x in load[0]) if load[0] else "?",
            ", ".join("%.2f" % x for x in load[1]) if load[1] else "?",
        ),
        "",
        "| benchmark | measured | target |",
        "|---|---|---|",
    ]
    row = lambda a, b, c: lines.append("| %s | %s | %s |" % (a, b, c))

    crit = s.get("criterion") or {}
    acc = crit.get("module_c_decision_s3/accepted", {}).get("median_ns")
    rej = crit.get("module_c_decision_s3/rejected", {}).get("median_ns")
    if acc is not None and rej is not None:
        worst = max(acc, rej) / 1000
        row(
            "one Module C decision, s3, accepted / rejected (criterion median)",
            "%s / %s" % (fmt_us(acc / 1000), fmt_us(rej / 1000)),
            "≤ 200 µs — %s" % verdict(worst <= 200),
        )
    else:
        row("one Module C decision, s3 (criterion)", "not measured", "≤ 200 µs")
    inj = [crit.get("module_c_decision_s3/injected_%s" % k, {}).get("median_ns") for k in ["accepted", "rejected"]]
    if None not in inj:
        row(
            "one Module C decision, s3, the injector's alerts, accepted / rejected (criterion median)",
            "%s / %s" % (fmt_us(inj[0] / 1000), fmt_us(inj[1] / 1000)),
            "≤ 200 µs — %s" % verdict(max(inj) / 1000 <= 200),
        )
    names = [("alone", "alone"), ("prefetch", "the backlog prefetch on a second thread"), ("lookahead", "on two threads (lookahead)")]
    batch = [(what, crit.get("module_c_backlog_s3/batch8_%s" % k, {}).get("median_ns")) for k, what in names]
    batch = [(what, ns) for what, ns in batch if ns is not None]
    if len(batch) > 1:
        row(
            "8 of the injector's alerts waiting, s3, per decision: %s (criterion median / 8)" % " vs ".join(w for w, _ in batch),
            " vs ".join(fmt_us(ns / 8000) for _, ns in batch),
            "—",
        )

    for key, what in [("ipc_same_cpu", "one CPU (0,0)"), ("ipc_cross_cpu", "two CPUs (0,1)")]:
        part = s.get(key) or {}
        med = [x for x in part.get("medians", []) if x.get("payload") == "alert" and x.get("mode") == "waitset"]
        if med and "iceoryx2" in med[0] and "uds" in med[0]:
            x = med[0]
            i, u = x["iceoryx2"]["p50_us"], x["uds"]["p50_us"]
            row(
                "blocking alert hop, pinned to %s, median of %d runs' p50: iceoryx2 vs Unix socket" % (what, x["runs"]),
                "%s vs %s (ratio %.2f)" % (fmt_us(i), fmt_us(u), i / u),
                "≤ the socket — %s" % verdict(i <= u),
            )
        else:
            row("blocking alert hop, pinned to %s" % what, "not measured", "≤ the socket")

    ipc = s.get("ipc") or {}
    res = ipc.get("results", [])
    for mode in ["waitset", "busy_poll"]:
        cells = []
        for p in ["alert", "plan40", "plan200"]:
            get = lambda t: next((r["p50_us"] for r in res if r["payload"] == p and r["mode"] == mode and r["transport"] == t), None)
            i, u = get("iceoryx2"), get("uds")
            if i is not None and u is not None:
                cells.append("%s: %s vs %s" % (p, fmt_us(i), fmt_us(u)))
        row(
            "IPC hop p50, %s, not pinned, iceoryx2 vs Unix socket" % mode,
            "; ".join(cells) if cells else "not measured",
            "—",
        )

    alerts = s.get("alerts") or {}
    goals = {100: 1000.0, 1000: 2000.0}
    rows = alerts.get("alerts", [])
    # Runs before the backlog modes have "prefetch" (a bool) instead.
    mode = lambda r: r.get("backlog") or ("prefetch" if r.get("prefetch") else "sequential")
    first = rows[0] if rows else {}
    shown = mode(first)
    for r in rows:
        rate = r.get("rate_per_s")
        if mode(r) != shown:
            r = dict(r, preset="%s, backlog %s" % (r.get("preset"), mode(r)))
        lat = (r.get("latency_us") or {}).get("all") or {}
        p50, p99 = lat.get("p50"), lat.get("p99")
        parts = []
        for k in ["transport_us", "queueing_us", "publish_us"]:
            v = r.get(k)
            if isinstance(v, dict) and "p99" in v:
                parts.append("%s p99 %s" % (k.split("_")[0], fmt_us(v["p99"])))
        comp = r.get("compute_us") or {}
        for k in ["accepted", "rejected"]:
            v = comp.get(k)
            if isinstance(v, dict) and v.get("p99") is not None:
                parts.append("compute (%s) p99 %s" % (k, fmt_us(v["p99"])))
        lost = r.get("missing", 0)
        measured = "p50 %s, p99 %s; %s; achieved %.0f/s, adjuster utilisation %.2f; %d lost" % (
            fmt_us(p50), fmt_us(p99), ", ".join(parts) or "no split",
            r.get("achieved_rate_per_s", float("nan")), r.get("adjuster_utilisation", float("nan")), lost,
        )
        goal = goals.get(int(rate)) if rate is not None else None
        if goal is not None and p99 is not None:
            target = "p99 ≤ %s, 0 lost — %s" % (fmt_us(goal), verdict(p99 <= goal and lost == 0))
        elif rate is not None and int(rate) >= 5000:
            # Sustained: sent at the rate, every alert decided, and a queue
            # that stays short (at utilisation 0.8 a queue of independent
            # arrivals waits well under a millisecond at p99; one that grew
            # for seconds is a rate the adjuster does not keep up with).
            queue_p99 = (r.get("queueing_us") or {}).get("p99", float("inf"))
            target = "≥ 5 000 alerts/s, queueing p99 ≤ 10 ms — %s" % verdict(
                not r.get("saturated", True)
                and r.get("achieved_rate_per_s", 0) >= 0.98 * rate
                and lost == 0
                and queue_p99 <= 10_000
            )
        else:
            target = "0 lost — %s" % verdict(lost == 0)
        row("alert → decision, %s, %s alerts/s, real time, 5 processes" % (r.get("preset"), int(rate)), measured, target)

    fc = s.get("forecast") or {}
    for k, v in (fc.get("targets") or {}).items():
        if isinstance(v, dict) and "p50_us" in v:
            name = k.split("_le_")[0].replace("_", " ")
            row("forecast inference (tract, 1 thread), %s" % name, "p50 %s" % fmt_us(v["p50_us"]),
                "≤ %s — %s" % (fmt_us(v.get("target_us")), verdict(v.get("met"))))

    plan = s.get("plan") or {}
    for k, t in (plan.get("targets") or {}).items():
        if not isinstance(t, dict) or "_le_" not in k:
            continue
        case, goal = k.split("_le_", 1)
        goal_s = float(goal.replace("_s", "").replace("_", "."))
        field = (t.get("measured") or "optimize_s").split()[0]
        label = case.replace("_2_threads", ", 2 threads").replace("uavs200", "200 UAVs × 200 tasks")
        row("planning run, %s (%s), %s" % (label, plan.get("method"), field),
            "%.2f s" % t.get(field, float("nan")),
            "≤ %g s — %s" % (goal_s, verdict(t.get("met"))))
    growth = (plan.get("targets") or {}).get("growth_no_worse_than_linear")
    if isinstance(growth, dict):
        row("planning: time per (call × task × UAV), largest size against the smallest",
            "%.2f×" % growth.get("max_optimize_ratio", float("nan")),
            "≤ 1.2× — %s" % verdict(growth.get("met")))

    tim = s.get("timings_s") or {}
    if "suite" in tim:
        clean = s.get("clean_build")
        row("whole suite (`benches/run-suite.sh`)%s" % (" from a clean clone" if clean else ", built before"),
            "%.1f min, of it the build %.1f min" % (tim["suite"] / 60, tim.get("build", 0) / 60),
            "≤ 15 min from a clean clone — %s" % (verdict(tim["suite"] <= 900) if clean else "not measured from a clean clone"))
    return "\n".join(lines) + "\n"


def main(argv):
    args = argv[1:]
    readme = None
    if "--readme" in args:
        i = args.index("--readme")
        if i + 1 >= len(args):
            print("suite-table: --readme needs a file", file=sys.stderr)
            return 2
        readme = args[i + 1]
        del args[i : i + 2]
    if len(args) > 1 or any(a.startswith("-") for a in args):
        print(__doc__, file=sys.stderr)
        return 2
    path = args[0] if args else "results/bench/suite.json"
    try:
        with open(path) as f:
            suite = json.load(f)
    except (OSError, ValueError) as e:
        print("suite-table: cannot read %s: %s" % (path, e), file=sys.stderr)
        return 2
    out = table(suite)
    if readme is None:
        sys.stdout.write(out)
        return 0
    try:
        text = open(readme).read()
    except OSError as e:
        print("suite-table: cannot read %s: %s" % (readme, e), file=sys.stderr)
        return 2
    if BEGIN not in text or END not in text:
        print("suite-table: %s has no %s ... %s markers" % (readme, BEGIN, END), file=sys.stderr)
        return 2
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    with open(readme, "w") as f:
        f.write(head + BEGIN + "\n" + out + END + tail)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
