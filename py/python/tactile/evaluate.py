"""The evaluation protocol of ``paper.md`` and its metrics.

Protocol: chronological 70/15/15 split per side; normalisation and the
metrics' channel ranges from the training split; on the test split the
predictor receives W = 10 samples, predicts the next H = 10, and the origin
moves on by H (the GP refits there). Windows may reach back into the
validation split for their history, never into the samples being predicted.
Ground truth is always the real sample.

Metrics per channel and horizon step (``y`` real, ``y_hat`` predicted,
``var`` the predictive variance):

- ``acc_rel``   share with ``|y_hat - y| / (|y| + 1e-8) < 0.1``;
- ``acc_range`` share with ``|y_hat - y| <= 0.1 (P99 - P1)`` of the channel on
  the training split (the headline metric);
- ``rmse``, ``nrmse`` (RMSE / training std of the channel);
  ``acc_range`` and ``nrmse`` are NaN for a channel constant on the training
  split, which the report's averages over channels leave out;
- ``nlpd`` mean ``1/2 log(2 pi var) + (y - y_hat)^2 / (2 var)`` and ``cov95``
  share with ``|y - y_hat| <= 1.96 sqrt(var)`` (probabilistic methods only).

Methods: ``zoh``, ``linear``, ``gp`` (online sliding-window GP), ``lefo``,
``lefo-sfv``, ``gp-nn`` (all channels), ``gp-sfv`` (SFV channels); the
network methods for each architecture and seed.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tactile.data import Normaliser, Recording, split_chronological

__all__ = ["METHODS", "EvalOptions", "channel_metrics", "channel_scales", "evaluate_recording", "read_rows", "write_rows"]

METHODS = ("zoh", "linear", "gp", "lefo", "lefo-sfv", "gp-nn", "gp-sfv")
NN_METHODS = ("lefo", "lefo-sfv", "gp-nn", "gp-sfv")
FIELDS = ("trace", "side", "method", "arch", "seed", "channel", "horizon",
          "acc_rel", "acc_range", "rmse", "nrmse", "nlpd", "cov95", "n")


def channel_metrics(y: np.ndarray, y_hat: np.ndarray, var: np.ndarray | None, rng99: np.ndarray,
                    std: np.ndarray) -> dict[str, np.ndarray]:
    """Metrics ``[H, C]`` for real ``y`` and predictions ``y_hat`` ``[k, H, C]`` (raw units)."""
    err = y_hat - y
    out = {
        "acc_rel": (np.abs(err) / (np.abs(y) + 1e-8) < 0.1).mean(0),
        # NaN where the channel's training range is empty (see channel_scales).
        "acc_range": np.where(np.isnan(rng99), np.nan, (np.abs(err) <= 0.1 * rng99).mean(0)),
        "rmse": np.sqrt((err**2).mean(0)),
    }
    out["nrmse"] = out["rmse"] / std
    if var is not None:
        v = np.maximum(var, 1e-300)
        out["nlpd"] = (0.5 * np.log(2 * math.pi * v) + err**2 / (2 * v)).mean(0)
        out["cov95"] = (np.abs(err) <= 1.96 * np.sqrt(v)).mean(0)
    else:
        out["nlpd"] = np.full(err.shape[1:], np.nan)
        out["cov95"] = np.full(err.shape[1:], np.nan)
    return out


@dataclass
class EvalOptions:
    """What :func:`evaluate_recording` runs."""

    architectures: list[str] = field(default_factory=lambda: ["fc", "lstm", "resnet"])
    seeds: int = 10
    epochs: int = 40
    methods: list[str] | None = None
    window: int = 10
    horizon: int = 10
    max_train_windows: int = 12000
    gp_history: int = 200
    gp_n_opt: int = 150
    sfv_scorer: str = "gp"
    threshold: float = 0.1
    min_keep: int = 6
    threads: int = 1
    # Adam, not the paper's SGD, which stays at the zero-order hold within
    # these epoch budgets (tactile.train.make_optimiser has the measurements).
    optimizer: str = "adam"


@dataclass
class _Stream:
    """One side's evaluation stream: validation + test rows, origins in the test part."""

    raw: np.ndarray
    norm: np.ndarray
    origins: np.ndarray
    normaliser: Normaliser
    rng99: np.ndarray
    std: np.ndarray


def channel_scales(train: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(P99 - P1, std)`` per channel of the training split ``[n, C]``, the scales of
    ``acc_range`` and NRMSE.

    A channel constant on the training split (force in a free-air task) has no
    range and no std: both are NaN there, so its acc_range and NRMSE are
    undefined (and left out of averages over channels) instead of a zero
    tolerance that fails every prediction but an exact hold. RMSE still
    reports it.
    """
    p99, p1 = np.percentile(train, 99, axis=0), np.percentile(train, 1, axis=0)
    std = train.std(0)
    return np.where(p99 - p1 > 0, p99 - p1, np.nan), np.where(std > 0, std, np.nan)


def _stream(values: np.ndarray, window: int, horizon: int, norm: Normaliser | None = None) -> _Stream:
    sp = split_chronological(values)
    normaliser = norm or Normaliser.fit(sp.train)
    raw = np.concatenate([sp.validation, sp.test])
    start = len(sp.validation)
    origins = np.arange(start + window, len(raw) - horizon + 1, horizon)
    rng99, std = channel_scales(sp.train)
    return _Stream(raw, normaliser.apply(raw), origins, normaliser, rng99, std)


def _truth(s: _Stream, horizon: int) -> np.ndarray:
    return np.stack([s.raw[t : t + horizon] for t in s.origins])


def _windows_at(norm: np.ndarray, origins: np.ndarray, window: int, cols) -> np.ndarray:
    return np.stack([norm[t - window : t][:, cols] for t in origins])


def _rows(trace, side, method, arch, seed, channels, m, n) -> list[dict]:
    rows = []
    h_count, c_count = m["rmse"].shape
    for h in range(h_count):
        for c in range(c_count):
            rows.append({"trace": trace, "side": side, "method": method, "arch": arch, "seed": seed,
                         "channel": channels[c], "horizon": h + 1,
                         **{k: float(m[k][h, c]) for k in ("acc_rel", "acc_range", "rmse", "nrmse",
                                                             "nlpd", "cov95")},
                         "n": n})
    return rows


def evaluate_recording(rec: Recording, opts: EvalOptions, progress: bool = False,
                       selections: dict | None = None) -> tuple[list[dict], dict]:
    """All methods on every side of ``rec``; returns metric rows and run information.

    ``selections`` maps a side to its SFV-selected channel indices; when
    absent they are computed with the ``opts.sfv_scorer`` scorer.
    """
    from tqdm.auto import tqdm

    from tactile.oracle import WindowGp, online_gp_forecast
    from tactile.train import TrainConfig, prepare

    methods = opts.methods or list(METHODS)
    unknown = set(methods) - set(METHODS)
    if unknown:
        raise ValueError(f"unknown methods {sorted(unknown)}; expected {METHODS}")
    w, hz = opts.window, opts.horizon
    rows: list[dict] = []
    info: dict = {"trace": rec.name, "sides": {}}
    selections = dict(selections or {})
    for side, trace in rec.sides.items():
        side_info: dict = {"train_seconds": {}}
        info["sides"][side] = side_info
        s = _stream(trace.values, w, hz)
        y = _truth(s, hz)
        chans = list(trace.channels)
        all_cols = list(range(len(chans)))

        def emit(method, arch, seed, mean_n, var_n):
            mean = s.normaliser.invert(mean_n)
            var = None if var_n is None else var_n * s.normaliser.std**2
            rows.extend(_rows(rec.name, side, method, arch, seed, chans,
                              channel_metrics(y, mean, var, s.rng99, s.std), len(y)))

        x_all = _windows_at(s.norm, s.origins, w, all_cols)
        if "zoh" in methods:
            emit("zoh", "-", 0, np.repeat(x_all[:, -1:, :], hz, 1), None)
        if "linear" in methods:
            slope = x_all[:, -1, :] - x_all[:, -2, :]
            steps = np.arange(1, hz + 1)[None, :, None]
            emit("linear", "-", 0, x_all[:, -1:, :] + steps * slope[:, None, :], None)
        if "gp" in methods:
            t0 = time.perf_counter()
            data = prepare(rec, side, all_cols, w, hz, opts.max_train_windows)
            gp = WindowGp(all_cols, len(chans), hz)
            gp.fit_scale(data.train_x, data.train_y)
            gp.optimise(data.train_x, data.train_y, n_opt=opts.gp_n_opt, seed=0)
            out = online_gp_forecast(gp, s.norm, s.origins, w, history=opts.gp_history)
            side_info["gp_seconds"] = time.perf_counter() - t0
            emit("gp", "-", 0, out.mean, out.var)
        need_sfv = any(m in methods for m in ("gp-sfv", "lefo-sfv"))
        if need_sfv and side not in selections:
            from tactile.sfv import score_subsets_gp, sfv_result

            t0 = time.perf_counter()
            res = sfv_result(score_subsets_gp(rec, side, progress=progress), opts.threshold, opts.min_keep)
            side_info["sfv"] = res
            side_info["sfv_seconds"] = time.perf_counter() - t0
            selections[side] = [chans.index(c) for c in res["selected"]]
        if side in selections:
            side_info["selected"] = [chans[i] for i in selections[side]]
        jobs = [(m, a, seed) for m in methods if m in NN_METHODS
                for a in opts.architectures for seed in range(opts.seeds)]
        for method, arch, seed in tqdm(jobs, desc=f"{rec.name} {side}", disable=not progress):
            cfg = TrainConfig(architecture=arch, method=method, epochs=opts.epochs, seed=seed,
                              max_train_windows=opts.max_train_windows, threads=opts.threads,
                              optimizer=opts.optimizer, progress=False)
            sel = selections.get(side)
            mean_n, var_n, secs = _train_and_predict(rec, side, method, cfg, sel, s, w)
            side_info["train_seconds"].setdefault(f"{method}/{arch}", []).append(secs)
            emit(method, arch, seed, mean_n, var_n)
    return rows, info


def _train_and_predict(rec, side, method, cfg, selected, s: _Stream, window: int):
    from tactile.train import predict_normalised, train_gp_nn

    if method in ("gp-nn", "gp-sfv"):
        inputs = list(range(len(rec.sides[side].channels)))
        trained = train_gp_nn(rec, side, inputs, cfg, history=selected if method == "gp-sfv" else None)
        x = _windows_at(s.norm, s.origins, window, inputs)
        mean, var = predict_normalised(trained.model, x)
        return mean, var, trained.train_seconds + trained.oracle_seconds
    from tactile.lefo import lefo_windows, train_lefo

    trained = train_lefo(rec, side, cfg, own_inputs=selected if method == "lefo-sfv" else None)
    x = lefo_windows(rec, trained, s.origins, window)
    mean, var = predict_normalised(trained.model, x)
    return mean, var, trained.train_seconds


def write_rows(rows: list[dict], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)


def read_rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("acc_rel", "acc_range", "rmse", "nrmse", "nlpd", "cov95"):
            r[k] = float(r[k])
        for k in ("seed", "horizon", "n"):
            r[k] = int(r[k])
    return rows
