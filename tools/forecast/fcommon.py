"""Shared data, feature and model code for the FORTUNE Module A forecaster.

Every rule here is meant to be reproduced exactly by the Rust side
(crate code that rebuilds the feature tensor from raw 5-minute counts and
runs the exported ONNX model).  The rules are also written out, as text, in
``SPEC_TEXT`` below, which is copied into models/parity_fixture.json.

Conventions
-----------
* A series-day has 288 five-minute counts, step k = minutes 5k..5k+4 after
  local midnight.  Days of a series are sorted by date (the CSV is not
  always sorted).
* Day index i refers to the i-th present day of the series in date order
  (calendar gaps are not filled).
"""

from __future__ import annotations

import csv
import datetime as _dt
import math
import os
from dataclasses import dataclass, field

import numpy as np

STEPS_PER_DAY = 288
L_HIS = 72          # input window: 72 steps = 6 h
L_PRED = 40         # forecast horizon: 40 steps = 3 h 20 min
N_FEATURES = 5
PLANNER_ORIGIN = 72  # 06:00
# Outage rule: a day is an outage day if it contains a run of at least
# OUTAGE_MIN_RUN consecutive zero counts inside steps
# [OUTAGE_FIRST_STEP, OUTAGE_LAST_STEP] (inclusive) = 06:00 .. 21:55.
OUTAGE_MIN_RUN = 12
OUTAGE_FIRST_STEP = 72
OUTAGE_LAST_STEP = 263
# Origins used for training / validation / "all test windows":
# o = ORIGIN_FIRST, ORIGIN_FIRST + stride, ... while o <= ORIGIN_LAST.
ORIGIN_FIRST = L_HIS                    # 72: input starts at 00:00 of the day
ORIGIN_LAST = STEPS_PER_DAY - L_PRED    # 248: target ends at 23:55 of the day
EVAL_STRIDE = 8

SPEC_TEXT = {
    "data": "flows_5min.csv: one row per series-day; counts s000..s287, step k = minutes 5k..5k+4 after local midnight. A series is identified by the value of the series column (ids 1-flughafenstras-1 and 1-flughafenstras-2 each cover two campaigns and are one series with a calendar gap: 566 series, 5388 series-days). Days of a series are sorted by ISO date; 'day index' is the position in that sorted list (calendar gaps are not filled). 'Previous calendar day' of date D means the row of the same series with date D minus 1 day, if present.",
    "outage": "A series-day is an OUTAGE day iff it contains a run of >= 12 consecutive zero counts within steps 72..263 inclusive (06:00-21:55). Outage days are never used as a window's day or as its previous day in training, validation or test metrics.",
    "split": "Per series with n days (sorted): n_train = floor(0.7 n), n_val = floor(0.2 n), n_test = n - n_train - n_val (always >= 1, so the last day is always test). Days [0, n_train) train, [n_train, n_train+n_val) validation, the rest test. With n = 5 this is 3/1/1, n = 6: 4/1/1, n = 13: 9/2/2. No series is dropped; a series with 0 usable train days (all train days outage) gets its min/max from all its train days, outage included.",
    "normalisation": "Per series: min = minimum and max = maximum of all 288 counts of all NON-outage train days (if every train day is an outage day: of all train days). scale = max - min, or 1.0 if max == min. norm(c) = (c - min) / scale; denorm(y) = y * scale + min. Computed in float64. train_mean_norm = norm(mean of all those counts).",
    "window": "A window is (series, day d, origin o) with 72 <= o <= 248. Input steps k = o-72 .. o-1 of day d (72 tokens, all inside day d), target = counts of day d at steps o .. o+39 (normalised). Planner origin o = 72 (06:00), i.e. input = 00:00-05:55 of the forecast day, target 06:00-09:15 (40 steps, the 40th step ends 09:20).",
    "features": "Per input token t = 0..71 with step k = o - 72 + t of day d (float32, computed in float64 then cast): f0 = norm(x_d[k]); f1 = norm(x_prev[k + 40]) where x_prev is the previous calendar day of d (so tokens t = 32..71 carry yesterday's values over the whole target horizon o..o+39); f2 = sin(2*pi*k/288); f3 = cos(2*pi*k/288); f4 = 1.0 if isoweekday(d) in {6,7} else 0.0. Fallback (inference only): if the previous calendar day is absent or is an outage day, f1 = train_mean_norm for every token. Training, validation and metric (a) windows require a present, non-outage previous day; such windows are skipped otherwise.",
    "origins": "Training / validation / test metric (a) windows use origins o = 72, 72+S, ... <= 248 (S = training stride for train, 8 for validation and test), on days of the split whose day and previous calendar day are present and not outage days.",
    "model_io": "ONNX input 'x' float32 [batch, 72, 5], output 'y' float32 [batch, 40] = normalised counts for steps o .. o+39.",
    "activation_windows": "pred_counts[h] = denorm(y[h]) in float64, h = 0..39 (h = 0 is 06:00). smoothed[h] = centred 3-step moving average with shrinking edges: smoothed[0] = (c0+c1)/2, smoothed[39] = (c38+c39)/2, else (c[h-1]+c[h]+c[h+1])/3. active[h] = smoothed[h] >= o_star. Then every single inactive step h (1 <= h <= 38) with active[h-1] and active[h+1] (judged on the mask BEFORE merging) becomes active. Windows = maximal runs of active steps as [start, end] inclusive step indices 0..39; runs with end - start + 1 < 2 are dropped.",
    "o_star": "o_star of a series for forecast day d = 75th percentile (numpy.percentile default 'linear' method: sort the values v, p = 0.75 (n-1), i = floor(p), o* = v[i] + (p - i)(v[i+1] - v[i]), v[i+1] := v[i] if i = n-1) of the pooled counts at steps 72..111 (06:00-09:15, 40 per day) of every NON-outage day of the series dated before d. If there is no such day, pool all days before d.",
    "metrics": "MSE in normalised units = mean over windows and the 40 horizon steps of (y_pred - y_true)^2, y_true = norm(count). seasonal_naive: y_pred[h] = norm(x_prev[o+h]); persistence: y_pred[h] = norm(x_d[o-1]). (a) all test windows with origins 72,80,...,248; (b) the o = 72 window of each series' last day if the last day is not an outage (fallback f1 used where the previous day is missing/outage; seasonal_naive then predicts train_mean_norm).",
}


@dataclass
class Series:
    name: str
    dates: list            # list of datetime.date, sorted
    weekday: np.ndarray    # isoweekday per day
    counts: np.ndarray     # [n_days, 288] int64
    outage: np.ndarray = field(default=None)      # [n_days] bool
    n_train: int = 0
    n_val: int = 0
    vmin: float = 0.0
    vmax: float = 1.0
    scale: float = 1.0
    train_mean_norm: float = 0.0
    prev_idx: np.ndarray = field(default=None)    # [n_days] index of previous calendar day or -1

    def norm(self, c):
        return (np.asarray(c, dtype=np.float64) - self.vmin) / self.scale

    def denorm(self, y):
        return np.asarray(y, dtype=np.float64) * self.scale + self.vmin

    def split_of(self, i):
        if i < self.n_train:
            return "train"
        if i < self.n_train + self.n_val:
            return "val"
        return "test"


def is_outage(day_counts) -> bool:
    run = 0
    for k in range(OUTAGE_FIRST_STEP, OUTAGE_LAST_STEP + 1):
        if day_counts[k] == 0:
            run += 1
            if run >= OUTAGE_MIN_RUN:
                return True
        else:
            run = 0
    return False


def split_sizes(n: int):
    n_train = (7 * n) // 10
    n_val = (2 * n) // 10
    return n_train, n_val, n - n_train - n_val


def load_series(data_dir: str) -> list:
    path = os.path.join(data_dir, "flows_5min.csv")
    rows = {}
    with open(path, newline="") as f:
        rd = csv.reader(f)
        header = next(rd)
        assert header[:3] == ["series", "date", "isoweekday"], header[:3]
        assert len(header) == 3 + STEPS_PER_DAY
        for r in rd:
            rows.setdefault(r[0], []).append(
                (_dt.date.fromisoformat(r[1]), int(r[2]), [int(v) for v in r[3:]]))
    out = []
    for name in sorted(rows):
        lst = sorted(rows[name], key=lambda t: t[0])
        if len({t[0] for t in lst}) != len(lst):
            raise ValueError(f"series {name}: duplicate dates")
        s = Series(name=name,
                   dates=[t[0] for t in lst],
                   weekday=np.array([t[1] for t in lst], dtype=np.int64),
                   counts=np.array([t[2] for t in lst], dtype=np.int64))
        prepare_series(s)
        out.append(s)
    return out


def prepare_series(s: Series):
    n = len(s.dates)
    s.outage = np.array([is_outage(s.counts[i]) for i in range(n)], dtype=bool)
    s.n_train, s.n_val, _ = split_sizes(n)
    idx = {d: i for i, d in enumerate(s.dates)}
    s.prev_idx = np.array([idx.get(d - _dt.timedelta(days=1), -1) for d in s.dates], dtype=np.int64)
    tr = [i for i in range(s.n_train) if not s.outage[i]]
    if not tr:
        tr = list(range(s.n_train))
    if tr:
        vals = s.counts[tr].astype(np.float64)
        s.vmin = float(vals.min())
        s.vmax = float(vals.max())
        mean = float(vals.mean())
    else:  # n_train == 0 cannot happen for n >= 2; keep a defined value anyway
        s.vmin, s.vmax, mean = 0.0, 1.0, 0.0
    s.scale = (s.vmax - s.vmin) if s.vmax > s.vmin else 1.0
    s.train_mean_norm = float((mean - s.vmin) / s.scale)


def prev_ok(s: Series, i: int) -> bool:
    p = s.prev_idx[i]
    return p >= 0 and not s.outage[p]


def build_features(s: Series, i: int, o: int) -> np.ndarray:
    """Feature tensor [L_HIS, N_FEATURES] (float32) for day i, origin o."""
    assert L_HIS <= o <= ORIGIN_LAST
    k = np.arange(o - L_HIS, o)
    x = s.norm(s.counts[i, k])
    if prev_ok(s, i):
        xp = s.norm(s.counts[s.prev_idx[i], k + L_PRED])
    else:
        xp = np.full(L_HIS, s.train_mean_norm, dtype=np.float64)
    ang = 2.0 * math.pi * k.astype(np.float64) / STEPS_PER_DAY
    wk = 1.0 if s.weekday[i] >= 6 else 0.0
    f = np.stack([x, xp, np.sin(ang), np.cos(ang), np.full(L_HIS, wk)], axis=1)
    return f.astype(np.float32)


def target_norm(s: Series, i: int, o: int) -> np.ndarray:
    return s.norm(s.counts[i, o:o + L_PRED]).astype(np.float32)


def origins(stride: int):
    return list(range(ORIGIN_FIRST, ORIGIN_LAST + 1, stride))


def windows_for_split(series: list, split: str, stride: int):
    """Return X [N,72,5], Y [N,40], meta [N,3] (series idx, day idx, origin)."""
    X, Y, M = [], [], []
    ors = origins(stride)
    for si, s in enumerate(series):
        for i in range(len(s.dates)):
            if s.split_of(i) != split or s.outage[i] or not prev_ok(s, i):
                continue
            for o in ors:
                X.append(build_features(s, i, o))
                Y.append(target_norm(s, i, o))
                M.append((si, i, o))
    if not X:
        return (np.zeros((0, L_HIS, N_FEATURES), np.float32), np.zeros((0, L_PRED), np.float32),
                np.zeros((0, 3), np.int64))
    return np.stack(X), np.stack(Y), np.array(M, dtype=np.int64)


def last_day_windows(series: list):
    """o = 72 window of each series' last day (skipped if the last day is an outage)."""
    X, Y, M = [], [], []
    for si, s in enumerate(series):
        i = len(s.dates) - 1
        if s.outage[i]:
            continue
        X.append(build_features(s, i, PLANNER_ORIGIN))
        Y.append(target_norm(s, i, PLANNER_ORIGIN))
        M.append((si, i, PLANNER_ORIGIN))
    return np.stack(X), np.stack(Y), np.array(M, dtype=np.int64)


def baseline_preds(series: list, meta: np.ndarray):
    sn, pe = [], []
    for si, i, o in meta:
        s = series[si]
        if prev_ok(s, i):
            sn.append(s.norm(s.counts[s.prev_idx[i], o:o + L_PRED]))
        else:
            sn.append(np.full(L_PRED, s.train_mean_norm))
        pe.append(np.full(L_PRED, s.norm(s.counts[i, o - 1])))
    return np.array(sn, dtype=np.float64), np.array(pe, dtype=np.float64)


# ---------------------------------------------------------------- windows

def o_star(s: Series, i: int) -> float:
    hist = [j for j in range(i) if not s.outage[j]]
    if not hist:
        hist = list(range(i))
    vals = s.counts[hist, PLANNER_ORIGIN:PLANNER_ORIGIN + L_PRED].astype(np.float64).ravel()
    return float(np.percentile(vals, 75))


def smooth3(c):
    c = np.asarray(c, dtype=np.float64)
    n = len(c)
    out = np.empty(n)
    for h in range(n):
        lo, hi = max(0, h - 1), min(n - 1, h + 1)
        out[h] = c[lo:hi + 1].sum() / (hi - lo + 1)
    return out


def activation_windows(counts, ostar):
    sm = smooth3(counts)
    act = sm >= ostar
    merged = act.copy()
    for h in range(1, len(act) - 1):
        if not act[h] and act[h - 1] and act[h + 1]:
            merged[h] = True
    wins, h, n = [], 0, len(merged)
    while h < n:
        if merged[h]:
            e = h
            while e + 1 < n and merged[e + 1]:
                e += 1
            if e - h + 1 >= 2:
                wins.append([int(h), int(e)])
            h = e + 1
        else:
            h += 1
    margin = float(np.min(np.abs(sm - ostar)))
    return wins, sm, margin


# ---------------------------------------------------------------- models

def _torch():
    import torch
    return torch


def make_model(kind: str):
    torch = _torch()
    nn = torch.nn

    class PositionalEncoding(nn.Module):
        def __init__(self, d_model: int, max_len: int):
            super().__init__()
            pe = torch.zeros(max_len, d_model)
            pos = torch.arange(max_len, dtype=torch.float64).unsqueeze(1)
            j2 = torch.arange(0, d_model, 2, dtype=torch.float64)
            div = torch.pow(10000.0, j2 / d_model)
            pe[:, 0::2] = torch.sin(pos / div).float()
            pe[:, 1::2] = torch.cos(pos / div).float()
            self.register_buffer("pe", pe.unsqueeze(0))

        def forward(self, z):
            return z + self.pe[:, :z.shape[1]]

    class TransformerForecaster(nn.Module):
        def __init__(self, d_model=64, nhead=4, layers=2, ff=128, dropout=0.1):
            super().__init__()
            self.proj = nn.Linear(N_FEATURES, d_model)
            self.pe = PositionalEncoding(d_model, L_HIS)
            layer = nn.TransformerEncoderLayer(d_model, nhead, dim_feedforward=ff, dropout=dropout,
                                               batch_first=True)
            self.enc = nn.TransformerEncoder(layer, num_layers=layers, enable_nested_tensor=False)
            self.head = nn.Linear(L_HIS * d_model, L_PRED)

        def forward(self, x):
            z = self.pe(self.proj(x))
            z = self.enc(z)
            return self.head(z.flatten(1))

    class LSTMForecaster(nn.Module):
        def __init__(self, hidden=64, layers=2):
            super().__init__()
            self.lstm = nn.LSTM(N_FEATURES, hidden, num_layers=layers, batch_first=True)
            self.head = nn.Linear(hidden, L_PRED)

        def forward(self, x):
            out, _ = self.lstm(x)
            return self.head(out[:, -1, :])

    if kind == "transformer":
        return TransformerForecaster()
    if kind == "lstm":
        return LSTMForecaster()
    raise ValueError(kind)


def mse(a, b) -> float:
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return float(np.mean((a - b) ** 2))
