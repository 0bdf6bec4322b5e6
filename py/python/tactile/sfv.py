"""Shapley feature values (SFV): score every channel subset once, then value and select.

Players are the M channels of one side. ``v(S)`` is a validation score of a
predictor that sees the window of the channels in S and predicts all C
channels over horizons 1..H; ``v(empty)`` predicts the training mean. Each
of the ``2^M`` subsets is scored exactly once (512 for M = 9, not the paper
code's M 2^(M-1) 2 = 4,608 trainings); the Shapley values, their efficiency
residual and the selection come from crates/sfv via :mod:`tactile.native`.
Only the per-subset scoring is done here.

Scores: ``acc_range`` (``tactile.evaluate``; a prediction within 10 % of the
channel's range counts as right) is the paper's accuracy. ``skill`` is the
mean over output channels of ``clip(1 - MSE_c(S) / MSE_c(empty), 0, 1)``
(explained variance, on [0, 1] like the accuracy, so the threshold 0.1 keeps
its meaning); ``acc_range`` rates "predict the mean" as good on a channel
that rests near its mean (force between contacts) and so undervalues that
channel's own history, which the skill does not.

Value functions (``tactile sfv --value``):

- ``trained`` (:func:`score_subsets_trained`) — the paper's: a predictor
  trained per subset, v(S) its accuracy on the validation split. The
  predictor is ridge regression from the flattened window of S to all H x C
  targets (with an intercept, so v(empty) is the training mean's score),
  fitted to the real training targets. The paper does not say which
  predictor; a linear one is what trains 2^M times in seconds. All subsets
  share one Gram matrix of the full window, so each fit is a solve on its
  block.
- ``gp-scorer`` (:func:`score_subsets_gp`) — the fast alternative: one
  SE-ARD GP (one set of hyperparameters for all outputs) is fitted by the
  log marginal likelihood on all channels; the GP for S uses the same
  hyperparameters with the length scales of S's inputs only (the ARD kernel
  restricted to those dimensions) and conditions on ``n_cond`` training
  windows. Seconds for M = 9.
- ``nn-scorer`` (:func:`score_subsets_nn`) — a small MLP per subset (2 hidden
  layers), all ``2^M - 1`` of them trained at once as one batched network
  (weights ``[B, in, out]``, inputs masked to S), against the GP oracle with
  the JSD loss; each subset's model is taken at its best validation JSD
  epoch. Minutes for M = 9 on two cores.

The predictor for S sees S only. The paper's GP+SFV network then reads the
windows of the selected channels alone; GP+SFV+ also reads and holds the
last sample of the others (``tactile.train.TrainConfig``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tactile.data import Recording
from tactile.native import shapley_values

__all__ = ["VALUES", "SubsetTable", "agreement", "score_subsets", "score_subsets_gp", "score_subsets_nn",
           "score_subsets_trained", "sfv_result"]

# The value functions by name (module docs); "trained" is the paper's.
VALUES = ("trained", "gp-scorer", "nn-scorer")


@dataclass
class SubsetTable:
    """``scores[mask]`` = v(S) for the subset whose bit i marks ``players[i]``."""

    players: list[str]
    scores: np.ndarray
    scorer: str
    seconds: float


METRICS = ("skill", "acc_range")


def _acc_range(mean_n: np.ndarray, y_n: np.ndarray, std: np.ndarray, rng99: np.ndarray) -> np.ndarray:
    """acc_range per leading batch entry, averaged over (windows, H), then over the channels
    where it is defined; normalised inputs."""
    err = np.abs(mean_n - y_n) * std
    hits = (err <= 0.1 * rng99).mean(axis=(-3, -2))
    return np.nanmean(np.where(np.isnan(rng99), np.nan, hits), axis=-1)


def _skill(mean_n: np.ndarray, y_n: np.ndarray) -> np.ndarray:
    """Mean over channels of ``clip(1 - MSE_c / MSE_c(training mean), 0, 1)`` per batch entry."""
    mse = ((mean_n - y_n) ** 2).mean(axis=(-3, -2))
    base = (y_n**2).mean(axis=(-3, -2))
    return np.clip(1.0 - mse / np.maximum(base, 1e-12), 0.0, 1.0).mean(-1)


def _score(metric: str, mean_n, y_n, std, rng99):
    if metric == "skill":
        return _skill(mean_n, y_n)
    if metric == "acc_range":
        return _acc_range(mean_n, y_n, std, rng99)
    raise ValueError(f"unknown SFV metric {metric!r}; expected one of {METRICS}")


def _setup(rec: Recording, side: str, window: int, horizon: int, max_windows: int):
    from tactile._core import ChannelStats
    from tactile.train import prepare

    trace = rec.side(side)
    data = prepare(rec, side, range(len(trace.schema)), window, horizon, max_windows)
    stats = ChannelStats.from_trace(trace, *data.split[0])
    # The training range P99 - P1 of the protocol's acc_range; undefined (NaN) on a constant channel.
    rng99 = np.asarray(stats.p99) - np.asarray(stats.p1)
    return data, np.where(rng99 > 0, rng99, np.nan)


def score_subsets_gp(rec: Recording, side: str, window: int = 10, horizon: int = 10,
                     n_opt: int = 150, n_cond: int = 300, n_scale: int = 2000, seed: int = 0,
                     metric: str = "skill", progress: bool = False) -> SubsetTable:
    """v(S) for all subsets with the restricted-ARD GP scorer."""
    from tqdm.auto import tqdm

    from tactile.oracle import WindowGp

    t0 = time.perf_counter()
    data, rng99 = _setup(rec, side, window, horizon, 12000)
    c = len(data.channels)
    full = WindowGp(range(c), c, horizon, groups=[range(c)])
    full.optimise(data.train_x, data.train_y, n_opt=n_opt, seed=seed)
    assert full.hyper is not None, "optimise sets the hyperparameters"
    hyper = full.hyper[0]
    cond = np.unique(np.linspace(0, len(data.train_x) - 1, num=min(n_cond, len(data.train_x)))
                     .round().astype(int))
    # The residual scales need only a sample of the windows, not all of them.
    scale_idx = np.unique(np.linspace(0, len(data.train_x) - 1, num=min(n_scale, len(data.train_x)))
                          .round().astype(int))
    sx, sy = data.train_x[scale_idx], data.train_y[scale_idx]
    std = data.normaliser.std
    scores = np.empty(1 << c)
    scores[0] = _score(metric, np.zeros_like(data.val_y), data.val_y, std, rng99)
    for mask in tqdm(range(1, 1 << c), desc=f"sfv gp {side}", disable=not progress, leave=False):
        sel = [i for i in range(c) if mask >> i & 1]
        dims = np.arange(window * c).reshape(window, c)[:, sel].ravel()
        gp = WindowGp(sel, c, horizon, groups=[range(c)])
        gp.fit_scale(sx[:, :, sel], sy)
        gp.hyper = [hyper.restrict(dims)]
        gp.condition(data.train_x[cond][:, :, sel], data.train_y[cond])
        out = gp.predict(data.val_x[:, :, sel])
        scores[mask] = _score(metric, out.mean, data.val_y, std, rng99)
    return SubsetTable(list(data.channels), scores, "gp", time.perf_counter() - t0)


def score_subsets_nn(rec: Recording, side: str, window: int = 10, horizon: int = 10,
                     epochs: int = 30, hidden: int = 32, batch: int = 128, lr: float = 3e-3,
                     max_windows: int = 4000, seed: int = 0, threads: int = 2,
                     metric: str = "skill", oracle_n_opt: int = 150, oracle_n_cond: int = 800,
                     progress: bool = False) -> SubsetTable:
    """v(S) for all subsets from 2^M - 1 MLPs trained in one batched pass (JSD vs the GP oracle)."""
    import torch
    from tqdm.auto import tqdm

    from tactile.jsd import jsd_monte_carlo
    from tactile.oracle import WindowGp

    t0 = time.perf_counter()
    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    data, rng99 = _setup(rec, side, window, horizon, max_windows)
    c = len(data.channels)
    oracle = WindowGp(range(c), c, horizon).fit(data.train_x, data.train_y, n_opt=oracle_n_opt,
                                                n_cond=oracle_n_cond, seed=seed)
    lab_t, lab_v = oracle.predict(data.train_x), oracle.predict(data.val_x)
    masks = torch.tensor([[m >> i & 1 for i in range(c)] for m in range(1, 1 << c)],
                         dtype=torch.float32)  # [B, C]
    b_count, d_in, d_out = len(masks), window * c, 2 * horizon * c
    gen = torch.Generator().manual_seed(seed)

    def init(fan_in, fan_out, gain):
        return (torch.randn(b_count, fan_in, fan_out, generator=gen) * gain / fan_in**0.5).requires_grad_()

    w1, w2 = init(d_in, hidden, 2**0.5), init(hidden, hidden, 2**0.5)
    w3 = init(hidden, d_out, 0.1)
    b1 = torch.zeros(b_count, 1, hidden, requires_grad=True)
    b2 = torch.zeros(b_count, 1, hidden, requires_grad=True)
    b3 = torch.zeros(b_count, 1, d_out, requires_grad=True)
    params = [w1, w2, w3, b1, b2, b3]
    opt = torch.optim.Adam(params, lr=lr)

    def forward(x):  # x [n, W, C] -> mean, log_var [B, n, H, C]
        xm = x[None] * masks[:, None, None, :]
        z = torch.relu(torch.baddbmm(b1, xm.reshape(b_count, len(x), d_in), w1))
        z = torch.relu(torch.baddbmm(b2, z, w2))
        out = torch.baddbmm(b3, z, w3).reshape(b_count, len(x), 2, horizon, c)
        hold = (xm[:, :, -1, :] * masks[:, None, :])[:, :, None, :]
        return out[:, :, 0] + hold, torch.clamp(out[:, :, 1], -14.0, 6.0)

    f32 = torch.float32
    tx = torch.as_tensor(data.train_x, dtype=f32)
    tmu, tlv = torch.as_tensor(lab_t.mean, dtype=f32), torch.log(torch.as_tensor(lab_t.var, dtype=f32))
    vx = torch.as_tensor(data.val_x, dtype=f32)
    vmu, vlv = torch.as_tensor(lab_v.mean, dtype=f32), torch.log(torch.as_tensor(lab_v.var, dtype=f32))
    val_eps = torch.randn((8, b_count, *vmu.shape), generator=torch.Generator().manual_seed(seed + 1))
    std = data.normaliser.std
    best_jsd = np.full(b_count, np.inf)
    best_acc = np.zeros(b_count)
    for _ in tqdm(range(epochs), desc=f"sfv nn {side}", disable=not progress, leave=False):
        order = torch.randperm(len(tx), generator=gen)
        for i in range(0, len(order), batch):
            idx = order[i : i + batch]
            m, lv = forward(tx[idx])
            loss = jsd_monte_carlo(tmu[idx][None], tlv[idx][None], m, lv, samples=4,
                                   generator=gen).mean(dim=(1, 2, 3)).sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
        with torch.no_grad():
            m, lv = forward(vx)
            jsd = jsd_monte_carlo(vmu[None], vlv[None], m, lv, eps=val_eps).mean(dim=(1, 2, 3)).numpy()
            acc = _score(metric, m.double().numpy(), data.val_y[None], std, rng99)
        better = jsd < best_jsd
        best_jsd[better] = jsd[better]
        best_acc[better] = acc[better]
    scores = np.empty(1 << c)
    scores[0] = _score(metric, np.zeros_like(data.val_y), data.val_y, std, rng99)
    scores[1:] = best_acc
    return SubsetTable(list(data.channels), scores, "nn", time.perf_counter() - t0)


def score_subsets_trained(rec: Recording, side: str, window: int = 10, horizon: int = 10,
                          ridge: float = 1e-3, max_windows: int = 12000, metric: str = "acc_range",
                          progress: bool = False) -> SubsetTable:
    """v(S) for all subsets: a ridge predictor trained on S, scored on the validation split.

    ``ridge`` is the penalty per training window (normalised units); it keeps
    the solve well posed where the window's samples are nearly collinear.
    """
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    data, rng99 = _setup(rec, side, window, horizon, max_windows)
    c = len(data.channels)
    n, k = len(data.train_x), len(data.val_x)
    # Features: the window [W, C] flattened time-major, then a constant for the intercept.
    xt = np.concatenate([data.train_x.reshape(n, -1), np.ones((n, 1))], axis=1)
    xv = np.concatenate([data.val_x.reshape(k, -1), np.ones((k, 1))], axis=1)
    yt = data.train_y.reshape(n, -1)
    gram, cross = xt.T @ xt, xt.T @ yt
    penalty = ridge * n * np.eye(len(gram))
    penalty[-1, -1] = 0.0  # the intercept is not shrunk
    dims = np.arange(window * c).reshape(window, c)
    std = data.normaliser.std
    scores = np.empty(1 << c)
    for mask in tqdm(range(1 << c), desc=f"sfv trained {side}", disable=not progress, leave=False):
        sel = [i for i in range(c) if mask >> i & 1]
        cols = np.concatenate([dims[:, sel].ravel(), [window * c]]).astype(int)
        coef = np.linalg.solve(gram[np.ix_(cols, cols)] + penalty[np.ix_(cols, cols)], cross[cols])
        pred = (xv[:, cols] @ coef).reshape(data.val_y.shape)
        scores[mask] = _score(metric, pred, data.val_y, std, rng99)
    return SubsetTable(list(data.channels), scores, "trained", time.perf_counter() - t0)


def score_subsets(value: str, rec: Recording, side: str, seed: int = 0, nn_epochs: int = 30,
                  progress: bool = False) -> SubsetTable:
    """v(S) for all subsets with the value function named ``value`` (one of :data:`VALUES`)."""
    if value == "trained":
        return score_subsets_trained(rec, side, progress=progress)
    if value == "gp-scorer":
        return score_subsets_gp(rec, side, seed=seed, progress=progress)
    if value == "nn-scorer":
        return score_subsets_nn(rec, side, seed=seed, epochs=nn_epochs, progress=progress)
    raise ValueError(f"unknown SFV value function {value!r}; expected one of {', '.join(VALUES)}")


def sfv_result(table: SubsetTable, threshold: float = 0.1, min_keep: int | None = None) -> dict:
    """Shapley values and the selection.

    The paper's rule (``min_keep=None``): the channels with phi >= ``threshold``;
    when none passes, the single best, and the ``rule`` says so (a network
    needs one input). ``min_keep`` (the ``+`` methods) also keeps the top
    ``min_keep`` channels, so a scorer that rates few channels above the
    threshold still leaves the network several histories to read.
    """
    phi = shapley_values(table.scores, table.players)
    order = np.argsort(-phi, kind="stable")
    keep = {int(i) for i in np.flatnonzero(phi >= threshold)}
    if min_keep is not None:
        keep |= {int(i) for i in order[:min_keep]}
        rule = f"phi >= {threshold}, at least the top {min_keep}"
    elif keep:
        rule = f"phi >= {threshold}"
    else:
        keep = {int(order[0])}
        rule = f"phi >= {threshold}; none passed, so the single best ({table.players[int(order[0])]})"
    full = (1 << len(table.players)) - 1
    return {
        "scorer": table.scorer,
        "players": table.players,
        "shapley": [float(v) for v in phi],
        "v_full": float(table.scores[full]),
        "v_empty": float(table.scores[0]),
        "efficiency_residual": float(phi.sum() - (table.scores[full] - table.scores[0])),
        "selected": [table.players[i] for i in sorted(keep)],
        "rule": rule,
        "scores": [float(v) for v in table.scores],
        "score_seconds": table.seconds,
    }


def agreement(a: dict, b: dict) -> dict:
    """How two SFV results agree: Jaccard index of the selections, Spearman rho of the values."""
    from scipy.stats import spearmanr

    sa, sb = set(a["selected"]), set(b["selected"])
    rho = spearmanr(a["shapley"], b["shapley"]).statistic
    return {"jaccard": len(sa & sb) / max(1, len(sa | sb)), "spearman": float(rho),
            "both": sorted(sa & sb), "only_" + a["scorer"]: sorted(sa - sb),
            "only_" + b["scorer"]: sorted(sb - sa)}
