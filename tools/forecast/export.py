#!/usr/bin/env python3
"""Evaluate the trained Module A forecasters, export them to ONNX and write
the Rust parity fixture.

Inputs: checkpoints written by train.py.  Outputs (in --out):

    transformer.onnx, lstm.onnx   opset 17, input "x" [batch,72,5] float32,
                                  output "y" [batch,40] float32 (dynamic batch)
    parity_fixture.json           raw counts, features, outputs, windows, spec text
    metrics.json                  val / test MSE of transformer, lstm,
                                  seasonal_naive and persistence

Example:
    python tools/forecast/export.py --data /path/to/basel-radar \
        --transformer-ckpt RUN/transformer.pt --lstm-ckpt RUN2/lstm.pt --out models
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fcommon as fc  # noqa: E402

KINDS = ["transformer", "lstm"]


def parse_args(argv=None):
    p = argparse.ArgumentParser(
        description="Evaluate, export to ONNX and write the parity fixture for the Module A forecasters.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--data", required=True, help="directory holding flows_5min.csv")
    p.add_argument("--ckpt", default=None, help="directory holding transformer.pt and lstm.pt")
    p.add_argument("--transformer-ckpt", default=None, help="path of transformer.pt (overrides --ckpt)")
    p.add_argument("--lstm-ckpt", default=None, help="path of lstm.pt (overrides --ckpt)")
    p.add_argument("--out", required=True, help="output directory (ONNX, fixture, metrics)")
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    p.add_argument("--fixture-cases", type=int, default=5, help="number of series-days in the fixture (3..5)")
    return p.parse_args(argv)


def busy_series(series):
    """Approximation of SPEC section 2 'usable' series, for reporting only:
    >= 8 days, mean >= 10 vehicles / 5 min over steps 72..111 of the non-outage
    days before the last day, last day not an outage."""
    out = []
    for si, s in enumerate(series):
        n = len(s.dates)
        if n < 8 or s.outage[n - 1]:
            continue
        hist = [j for j in range(n - 1) if not s.outage[j]]
        if not hist:
            continue
        if s.counts[hist, 72:112].mean() >= 10.0:
            out.append(si)
    return set(out)


def predict(model, X, torch):
    model.eval()
    outs = []
    with torch.no_grad():
        for b in range(0, len(X), 1024):
            outs.append(model(torch.from_numpy(X[b:b + 1024])).numpy())
    return np.concatenate(outs) if outs else np.zeros((0, fc.L_PRED), np.float32)


def step_f1(pred_w, true_w):
    a = np.zeros(fc.L_PRED, bool)
    b = np.zeros(fc.L_PRED, bool)
    for s, e in pred_w:
        a[s:e + 1] = True
    for s, e in true_w:
        b[s:e + 1] = True
    tp = int((a & b).sum())
    fp = int((a & ~b).sum())
    fn = int((~a & b).sum())
    return tp, fp, fn


def main(argv=None):
    args = parse_args(argv)
    import torch
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    import onnxruntime as ort
    import onnx

    series = fc.load_series(args.data)
    busy = busy_series(series)
    ck = {
        "transformer": args.transformer_ckpt or os.path.join(args.ckpt, "transformer.pt"),
        "lstm": args.lstm_ckpt or os.path.join(args.ckpt, "lstm.pt"),
    }
    models = {}
    for k in KINDS:
        m = fc.make_model(k)
        m.load_state_dict(torch.load(ck[k], map_location="cpu"))
        m.eval()
        models[k] = m

    sets = {}
    sets["val"] = fc.windows_for_split(series, "val", fc.EVAL_STRIDE)
    sets["test_all"] = fc.windows_for_split(series, "test", fc.EVAL_STRIDE)
    sets["test_last_0600"] = fc.last_day_windows(series)

    preds = {}
    metrics = {"n_windows": {}, "mse": {}}
    for name, (X, Y, M) in sets.items():
        sn, pe = fc.baseline_preds(series, M)
        p = {k: predict(models[k], X, torch) for k in KINDS}
        p["seasonal_naive"] = sn
        p["persistence"] = pe
        preds[name] = p
        sub = np.array([int(si) in busy for si in M[:, 0]], dtype=bool)
        metrics["n_windows"][name] = int(len(X))
        metrics["n_windows"][name + "_busy"] = int(sub.sum())
        for k, v in p.items():
            metrics["mse"].setdefault(k, {})[name] = fc.mse(v, Y)
            metrics["mse"][k][name + "_busy"] = fc.mse(v[sub], Y[sub]) if sub.any() else None
    # how often the inference fallback (no usable previous day) was used on last days
    _, _, Ml = sets["test_last_0600"]
    metrics["last_day_fallback_count"] = int(sum(not fc.prev_ok(series[si], i) for si, i, _ in Ml))

    # activation-window agreement on last days of busy series (step-level)
    Xl, Yl, Ml = sets["test_last_0600"]
    agree = {}
    for k, v in preds["test_last_0600"].items():
        tp = fp = fn = 0
        for r, (si, i, o) in enumerate(Ml):
            if int(si) not in busy:
                continue
            s = series[si]
            ost = fc.o_star(s, i)
            pw, _, _ = fc.activation_windows(s.denorm(v[r]), ost)
            tw, _, _ = fc.activation_windows(s.counts[i, 72:112], ost)
            a, b, c = step_f1(pw, tw)
            tp, fp, fn = tp + a, fp + b, fn + c
        prec = tp / (tp + fp) if tp + fp else 0.0
        rec = tp / (tp + fn) if tp + fn else 0.0
        agree[k] = {"tp": tp, "fp": fp, "fn": fn, "precision": prec, "recall": rec,
                    "f1": (2 * prec * rec / (prec + rec)) if prec + rec else 0.0}
    metrics["active_step_agreement_last_day_busy"] = agree
    metrics["n_busy_series"] = len(busy)

    # ---------------------------------------------------------------- ONNX
    os.makedirs(args.out, exist_ok=True)
    Xt = sets["test_all"][0]
    check_x = Xt[:: max(1, len(Xt) // 256)][:256]
    onnx_info = {}
    for k in KINDS:
        m = models[k]
        m.eval()
        path = os.path.join(args.out, f"{k}.onnx")
        dummy = torch.from_numpy(check_x[:2].copy())
        # grad enabled on purpose: the Transformer fast path is not exportable.
        torch.onnx.export(m, (dummy,), path, dynamo=False, opset_version=17,
                          input_names=["x"], output_names=["y"],
                          dynamic_axes={"x": {0: "batch"}, "y": {0: "batch"}},
                          do_constant_folding=True)
        onnx.checker.check_model(onnx.load(path))
        sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
        y_ort = sess.run(["y"], {"x": check_x})[0]
        with torch.no_grad():
            y_pt = m(torch.from_numpy(check_x)).numpy()
        diff = float(np.max(np.abs(y_ort - y_pt)))
        y1 = sess.run(["y"], {"x": check_x[:1]})[0]
        diff1 = float(np.max(np.abs(y1 - y_pt[:1])))
        onnx_info[k] = {"file": f"{k}.onnx", "bytes": os.path.getsize(path),
                        "max_abs_diff_vs_torch": max(diff, diff1), "checked_windows": int(len(check_x))}
        print(f"[export] {k}: {path} {os.path.getsize(path)} bytes, max |ort - torch| = {max(diff, diff1):.2e}",
              file=sys.stderr, flush=True)
        if max(diff, diff1) > 1e-5:
            print(f"[export] WARNING: {k} ONNX differs from torch by more than 1e-5", file=sys.stderr)
    metrics["onnx"] = onnx_info

    # ---------------------------------------------------------------- fixture
    fixture = build_fixture(series, busy, models, torch, args.fixture_cases)
    fixture["onnx"] = onnx_info
    with open(os.path.join(args.out, "parity_fixture.json"), "w") as f:
        json.dump(fixture, f, indent=1)

    metrics["versions"] = {"torch": torch.__version__, "numpy": np.__version__,
                           "onnx": onnx.__version__, "onnxruntime": ort.__version__,
                           "python": sys.version.split()[0]}
    metrics["checkpoints"] = ck
    for k in KINDS:
        tj = os.path.join(os.path.dirname(ck[k]), f"{k}_train.json")
        if os.path.exists(tj):
            with open(tj) as f:
                info = json.load(f)
            metrics.setdefault("training", {})[k] = {kk: vv for kk, vv in info.items() if kk != "history"}
    with open(os.path.join(args.out, "metrics.json"), "w") as f:
        json.dump(metrics, f, indent=1)
    print_table(metrics)


def print_table(metrics):
    cols = ["val", "test_all", "test_last_0600", "test_all_busy", "test_last_0600_busy"]
    print("model           " + "".join(f"{c:>22}" for c in cols), file=sys.stderr)
    for k, v in metrics["mse"].items():
        print(f"{k:16}" + "".join(f"{v[c]:22.5f}" if v[c] is not None else f"{'-':>22}" for c in cols),
              file=sys.stderr)
    print("n_windows: " + json.dumps(metrics["n_windows"]), file=sys.stderr)


def pick_cases(series, busy, n_cases):
    """Deterministic choice of fixture series-days (all in the test split):
    last days of busy series with a usable previous day, one non-last test
    day, and one last day that needs the previous-day fallback (if any)."""
    names = sorted(busy, key=lambda si: series[si].name)
    cases = []
    last_ok = [si for si in names if fc.prev_ok(series[si], len(series[si].dates) - 1)]
    last_fb = [si for si in names if not fc.prev_ok(series[si], len(series[si].dates) - 1)]
    # spread the last-day picks over the sorted list
    for j in range(min(2, len(last_ok))):
        si = last_ok[(j * len(last_ok)) // 2]
        cases.append((si, len(series[si].dates) - 1, "last day"))
    for si in names:
        s = series[si]
        n = len(s.dates)
        first_test = s.n_train + s.n_val
        cand = [i for i in range(first_test, n - 1) if not s.outage[i] and fc.prev_ok(s, i)]
        if cand:
            cases.append((si, cand[0], "non-last test day"))
            break
    if last_fb:
        si = last_fb[0]
        cases.append((si, len(series[si].dates) - 1, "last day, previous-day fallback"))
    j = 1
    while len(cases) < n_cases and j < len(last_ok):
        si = last_ok[(j * len(last_ok)) // 3 + 1]
        if all(c[0] != si for c in cases):
            cases.append((si, len(series[si].dates) - 1, "last day"))
        j += 1
    return cases[:n_cases]


def build_fixture(series, busy, models, torch, n_cases):
    cases = []
    for si, i, why in pick_cases(series, busy, n_cases):
        s = series[si]
        o = fc.PLANNER_ORIGIN
        X = fc.build_features(s, i, o)
        ost = fc.o_star(s, i)
        days = []
        for j in range(i + 1):
            days.append({"index": j, "date": s.dates[j].isoformat(), "isoweekday": int(s.weekday[j]),
                         "split": s.split_of(j), "outage": bool(s.outage[j]),
                         "counts": [int(c) for c in s.counts[j]]})
        true_counts = s.counts[i, o:o + fc.L_PRED]
        tw, tsm, tmargin = fc.activation_windows(true_counts, ost)
        out = {}
        for k, m in models.items():
            with torch.no_grad():
                y = m(torch.from_numpy(X[None])).numpy()[0]
            yc = s.denorm(y)
            w, sm, margin = fc.activation_windows(yc, ost)
            out[k] = {"y_norm": [float(v) for v in y], "y_counts": [float(v) for v in yc],
                      "smoothed": [float(v) for v in sm], "windows": w,
                      "min_abs_smoothed_minus_o_star": margin}
        cases.append({
            "why": why, "series": s.name, "date": s.dates[i].isoformat(), "day_index": i,
            "n_days_in_series": len(s.dates), "n_train": s.n_train, "n_val": s.n_val,
            "split": s.split_of(i), "is_last_day": i == len(s.dates) - 1,
            "origin_step": o, "prev_day_index": int(s.prev_idx[i]), "prev_day_used": bool(fc.prev_ok(s, i)),
            "min": s.vmin, "max": s.vmax, "scale": s.scale, "train_mean_norm": s.train_mean_norm,
            "o_star": ost,
            "features": [[float(v) for v in row] for row in X],
            "target_norm": [float(v) for v in fc.target_norm(s, i, o)],
            "true_counts": [int(v) for v in true_counts],
            "true_smoothed": [float(v) for v in tsm], "true_windows": tw,
            "outputs": out,
            "days": days,
        })
    return {
        "version": 1,
        "description": "Module A parity fixture: rebuild features from 'days' (raw counts of the series up to and "
                       "including the forecast day), run the ONNX models, derive activation windows. "
                       "Features and outputs must match within 1e-4; windows computed from the stored "
                       "outputs[model].y_counts must match exactly.",
        "L_his": fc.L_HIS, "L_pred": fc.L_PRED, "n_features": fc.N_FEATURES,
        "feature_names": ["x_norm", "x_prevday_norm_shifted_40", "sin_tod", "cos_tod", "weekend"],
        "spec": fc.SPEC_TEXT,
        "cases": cases,
    }


if __name__ == "__main__":
    main()
