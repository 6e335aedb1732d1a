#!/usr/bin/env python3
"""Independent re-implementation of the fixture rules (does NOT import
fcommon): rebuilds outage flags, min/max, o*, the feature tensor and the
activation windows of every case in models/parity_fixture.json from the
raw 'days', runs the ONNX models with onnxruntime and compares.  It is the
reference a Rust port can be read against.

    python tools/forecast/check_fixture.py --models models
Exit status 0 if everything matches (features/outputs within 1e-4,
windows exactly), 1 otherwise.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import sys

import numpy as np


def outage(c):
    run = 0
    for k in range(72, 264):
        run = run + 1 if c[k] == 0 else 0
        if run >= 12:
            return True
    return False


def percentile_linear(v, q):
    v = sorted(v)
    p = q * (len(v) - 1)
    i = int(math.floor(p))
    j = min(i + 1, len(v) - 1)
    return v[i] + (p - i) * (v[j] - v[i])


def windows(counts, ostar):
    n = len(counts)
    sm = []
    for h in range(n):
        lo, hi = max(0, h - 1), min(n - 1, h + 1)
        sm.append(sum(counts[lo:hi + 1]) / (hi - lo + 1))
    act = [s >= ostar for s in sm]
    mer = list(act)
    for h in range(1, n - 1):
        if not act[h] and act[h - 1] and act[h + 1]:
            mer[h] = True
    out, h = [], 0
    while h < n:
        if mer[h]:
            e = h
            while e + 1 < n and mer[e + 1]:
                e += 1
            if e - h + 1 >= 2:
                out.append([h, e])
            h = e + 1
        else:
            h += 1
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", default="models", help="directory with parity_fixture.json and the .onnx files")
    args = ap.parse_args(argv)
    import onnxruntime as ort
    fx = json.load(open(os.path.join(args.models, "parity_fixture.json")))
    sess = {k: ort.InferenceSession(os.path.join(args.models, f"{k}.onnx"), providers=["CPUExecutionProvider"])
            for k in ("transformer", "lstm")}
    ok = True
    for c in fx["cases"]:
        days = c["days"]
        n_total = c["n_days_in_series"]
        n_train = (7 * n_total) // 10
        out = [outage(d["counts"]) for d in days]
        assert out == [d["outage"] for d in days], "outage flags differ"
        tr = [j for j in range(min(n_train, len(days))) if not out[j]] or list(range(n_train))
        vals = [v for j in tr for v in days[j]["counts"]]
        vmin, vmax = float(min(vals)), float(max(vals))
        scale = vmax - vmin if vmax > vmin else 1.0
        mean_norm = (sum(vals) / len(vals) - vmin) / scale
        i = c["day_index"]
        hist = [j for j in range(i) if not out[j]] or list(range(i))
        ostar = percentile_linear([float(v) for j in hist for v in days[j]["counts"][72:112]], 0.75)
        d = dt.date.fromisoformat(days[i]["date"])
        prev = [j for j in range(len(days)) if dt.date.fromisoformat(days[j]["date"]) == d - dt.timedelta(days=1)]
        prev_ok = bool(prev) and not out[prev[0]]
        o = c["origin_step"]
        feats = []
        for t in range(72):
            k = o - 72 + t
            x = (days[i]["counts"][k] - vmin) / scale
            xp = (days[prev[0]]["counts"][k + 40] - vmin) / scale if prev_ok else mean_norm
            wk = 1.0 if days[i]["isoweekday"] >= 6 else 0.0
            feats.append([x, xp, math.sin(2 * math.pi * k / 288), math.cos(2 * math.pi * k / 288), wk])
        X = np.array(feats, dtype=np.float32)
        errs = {
            "min": abs(vmin - c["min"]), "max": abs(vmax - c["max"]), "o_star": abs(ostar - c["o_star"]),
            "features": float(np.max(np.abs(X - np.array(c["features"], dtype=np.float32)))),
        }
        for k, s in sess.items():
            y = s.run(["y"], {"x": X[None]})[0][0].astype(np.float64)
            errs[k] = float(np.max(np.abs(y - np.array(c["outputs"][k]["y_norm"]))))
            w_from_stored = windows(list(c["outputs"][k]["y_counts"]), ostar)
            w_from_ort = windows(list(y * scale + vmin), ostar)
            if w_from_stored != c["outputs"][k]["windows"] or w_from_ort != c["outputs"][k]["windows"]:
                ok = False
                print(f"  {k}: windows differ {w_from_stored} / {w_from_ort} vs {c['outputs'][k]['windows']}")
        if windows([float(v) for v in c["true_counts"]], ostar) != c["true_windows"]:
            ok = False
            print("  true windows differ")
        bad = {k: v for k, v in errs.items() if v > 1e-4}
        ok = ok and not bad
        print(f"{c['series']} {c['date']} ({c['why']}): max errors " +
              ", ".join(f"{k}={v:.1e}" for k, v in errs.items()) + (" FAIL" if bad else " ok"))
    print("fixture check: " + ("PASS" if ok else "FAIL"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
