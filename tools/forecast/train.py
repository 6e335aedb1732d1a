#!/usr/bin/env python3
"""Train the FORTUNE Module A forecasters (Transformer and LSTM baseline).

Reads the Basel 5-minute counts (DIR/flows_5min.csv), builds windows as
documented in fcommon.SPEC_TEXT (72-step input, 40-step normalised
target), trains with Adam + MSE and early stopping on validation MSE, keeps
the best-validation weights and writes

    OUT/<model>.pt           state_dict of the best epoch
    OUT/<model>_train.json   hyperparameters, per-epoch losses, wall time

Evaluation, ONNX export and the parity fixture are done by export.py
(which ``--model both`` runs at the end automatically, writing to
--models-out).

Training is CPU-only and single-threaded on purpose (the machine is shared
with Rust builds).  It is never run by CI.

Example (the command used for models/):
    nice -n 10 python tools/forecast/train.py --data /path/to/basel-radar \
        --out /tmp/fortune-forecast --model transformer --seed 0 --lr 1e-3
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fcommon as fc  # noqa: E402


def parse_args(argv=None):
    p = argparse.ArgumentParser(
        description="Train the Module A traffic-flow forecaster(s) on Basel 5-minute counts.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--data", required=True, help="directory holding flows_5min.csv (and series.csv)")
    p.add_argument("--out", required=True, help="directory for checkpoints and training logs")
    p.add_argument("--model", choices=["transformer", "lstm", "both"], default="both",
                   help="which model to train; 'both' trains them one after the other and then runs export.py")
    p.add_argument("--models-out", default=None,
                   help="with --model both: where export.py writes ONNX, fixture and metrics (default: OUT)")
    p.add_argument("--seed", type=int, default=0, help="seed for torch / numpy (init, shuffling, dropout)")
    p.add_argument("--max-epochs", type=int, default=300, help="upper bound on epochs")
    p.add_argument("--patience", type=int, default=15,
                   help="early stopping: stop after this many epochs without a new best validation MSE")
    p.add_argument("--lr", type=float, default=0.01, help="Adam learning rate (paper: 0.01)")
    p.add_argument("--batch-size", type=int, default=32, help="mini-batch size (paper: 32)")
    p.add_argument("--train-stride", type=int, default=8,
                   help="stride (5-min steps) between training-window origins 72..248 of each train day")
    p.add_argument("--clip", type=float, default=1.0, help="gradient-norm clipping (0 = off)")
    p.add_argument("--time-budget", type=float, default=0.0,
                   help="stop after the epoch in which this many wall seconds have passed (0 = no limit)")
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    return p.parse_args(argv)


def train_one(kind: str, args, series) -> dict:
    import torch
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    torch.use_deterministic_algorithms(True)

    t0 = time.time()
    Xtr, Ytr, _ = fc.windows_for_split(series, "train", args.train_stride)
    Xva, Yva, _ = fc.windows_for_split(series, "val", fc.EVAL_STRIDE)
    print(f"[{kind}] train windows {len(Xtr)}, val windows {len(Xva)} "
          f"(built in {time.time() - t0:.1f}s)", file=sys.stderr, flush=True)
    Xtr_t, Ytr_t = torch.from_numpy(Xtr), torch.from_numpy(Ytr)
    Xva_t, Yva_t = torch.from_numpy(Xva), torch.from_numpy(Yva)

    model = make(kind, args.seed)
    n_params = sum(p.numel() for p in model.parameters())
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    lossf = torch.nn.MSELoss()
    gen = torch.Generator().manual_seed(args.seed)

    def evaluate(X, Y):
        model.eval()
        tot, n = 0.0, 0
        with torch.no_grad():
            for b in range(0, len(X), 1024):
                pr = model(X[b:b + 1024])
                tot += float(((pr.double() - Y[b:b + 1024].double()) ** 2).sum())
                n += pr.numel()
        return tot / max(n, 1)

    best, best_epoch, best_state, bad = float("inf"), -1, None, 0
    history = []
    start = time.time()
    stop_reason = "max_epochs"
    for epoch in range(1, args.max_epochs + 1):
        te = time.time()
        model.train()
        perm = torch.randperm(len(Xtr_t), generator=gen)
        tot, nb = 0.0, 0
        for b in range(0, len(perm), args.batch_size):
            idx = perm[b:b + args.batch_size]
            opt.zero_grad()
            loss = lossf(model(Xtr_t[idx]), Ytr_t[idx])
            loss.backward()
            if args.clip > 0:
                torch.nn.utils.clip_grad_norm_(model.parameters(), args.clip)
            opt.step()
            tot += loss.item() * len(idx)
            nb += len(idx)
        tr_loss = tot / nb
        va = evaluate(Xva_t, Yva_t)
        history.append({"epoch": epoch, "train_mse": tr_loss, "val_mse": va, "secs": time.time() - te})
        improved = va < best
        if improved:
            best, best_epoch, bad = va, epoch, 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            bad += 1
        print(f"[{kind}] epoch {epoch:3d} train {tr_loss:.5f} val {va:.5f}{' *' if improved else ''} "
              f"({time.time() - te:.1f}s, total {time.time() - start:.0f}s)", file=sys.stderr, flush=True)
        if not np.isfinite(tr_loss) or not np.isfinite(va):
            stop_reason = "diverged (non-finite loss)"
            break
        if bad >= args.patience:
            stop_reason = f"early stopping (patience {args.patience})"
            break
        if args.time_budget > 0 and time.time() - start > args.time_budget:
            stop_reason = f"time budget {args.time_budget:.0f}s"
            break
    wall = time.time() - start
    if best_state is None:
        best_state = model.state_dict()
    os.makedirs(args.out, exist_ok=True)
    torch.save(best_state, os.path.join(args.out, f"{kind}.pt"))
    info = {
        "model": kind, "seed": args.seed, "lr": args.lr, "batch_size": args.batch_size,
        "max_epochs": args.max_epochs, "patience": args.patience, "train_stride": args.train_stride,
        "clip": args.clip, "time_budget": args.time_budget, "threads": args.threads,
        "n_params": n_params, "n_train_windows": int(len(Xtr)), "n_val_windows": int(len(Xva)),
        "epochs_run": len(history), "best_epoch": best_epoch, "best_val_mse": best,
        "stop_reason": stop_reason, "train_wall_s": wall, "history": history,
        "torch": torch.__version__, "numpy": np.__version__,
        "command": " ".join([os.path.basename(sys.executable)] + sys.argv),
    }
    with open(os.path.join(args.out, f"{kind}_train.json"), "w") as f:
        json.dump(info, f, indent=1)
    print(f"[{kind}] done: {len(history)} epochs, best val {best:.5f} at epoch {best_epoch}, "
          f"{wall:.0f}s, {stop_reason}", file=sys.stderr, flush=True)
    return info


def make(kind: str, seed: int):
    import torch
    torch.manual_seed(seed)
    return fc.make_model(kind)


def main(argv=None):
    args = parse_args(argv)
    series = fc.load_series(args.data)
    kinds = ["transformer", "lstm"] if args.model == "both" else [args.model]
    for k in kinds:
        train_one(k, args, series)
    if args.model == "both":
        import export
        export.main(["--data", args.data, "--ckpt", args.out, "--out", args.models_out or args.out,
                     "--threads", str(args.threads)])


if __name__ == "__main__":
    main()
