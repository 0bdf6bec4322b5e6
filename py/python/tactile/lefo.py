"""The LeFo baseline (Leader-Follower, Vahedifar & Zhang, IEEE MLSP 2025), per ``paper.md``.

One predictor per side. Its input is the window of *all* channels of *both*
sides (only the own side when a recording has one side, as the real trace);
its output is a Gaussian for every channel of its side over horizons 1..H.
It is trained on the real samples (not on a GP) with LeFo's two utilities:

- the robot's: ``KL(N(y, s0^2) || N(mu_Q, sigma_Q^2))``, the Gaussian KL to
  the real sample (``s0^2`` = 1e-4 in normalised units stands for the sensor
  resolution), which it minimises;
- the human's: ``I_KSG(y; mu_Q)``, the k-nearest-neighbour mutual
  information between real and predicted samples (Kraskov-Stoegbauer-
  Grassberger estimator 1, k = 11, per output column, averaged), which it
  maximises.

``TrainConfig.lefo_game`` picks how they are combined:

- ``"alternating"`` (``lefo``, the paper's): the min-max game played in
  turn. Each training batch gets one step of the robot's optimiser on the
  KL, then one step of the human's optimiser on ``-I``; the two optimisers
  are separate (their momentum belongs to their own utility). Batches hold
  at least :data:`GAME_BATCH` = 256 windows, so each point has k = 11
  neighbours in a sample large enough for the estimator. The KSG counts are
  step functions of the predictions, so the human's step follows
  :func:`soft_ksg_mi` (each neighbour count ``n_i = #{j: |d_ij| < eps_i}``
  becomes ``sum_j sigmoid((eps_i - |d_ij|) / (0.1 eps_i))``); the exact
  estimator :func:`ksg_mi` (with 1e-10 relative tie-breaking noise, as
  usual for KSG on data with repeated values) is computed on the same
  batches and recorded per epoch as ``ksg_exact`` in the history.
- ``"weighted"`` (``lefo+``, ``lefo-sfv``): one objective,
  ``KL - lambda I_soft`` with lambda = 0.1, on batches of at least 2k + 2.

LeFo+SFV is the same with the input restricted to the SFV-selected channels
in the way GP+SFV+ is (:mod:`tactile.models`, history channels): the network
reads the window of the selected own-side channels and of the other side,
and only the last sample of the own-side channels SFV leaves out, which it
holds through the skip. The two SFV methods thus differ only in their
training target (real samples with KL + MI against the GP posterior with
the JSD).
"""

from __future__ import annotations

import math
import time

import numpy as np

from tactile._core import Normalisation, windows
from tactile.data import Recording, data_digest, split_rows
from tactile.oracle import WindowGp

__all__ = ["GAME_BATCH", "KSG_K", "ksg_mi", "ksg_mi_columns", "lefo_windows", "require_aligned",
           "soft_ksg_mi", "train_lefo"]

KSG_K = 11
SENSOR_VAR = 1e-4
MI_WEIGHT = 0.1
GAME_BATCH = 256
TIE_NOISE = 1e-10


def ksg_mi(x: np.ndarray, y: np.ndarray, k: int = KSG_K, noise: float = TIE_NOISE,
           seed: int = 0) -> float:
    """KSG estimator 1 of I(X; Y) in nats for paired scalar samples ``x``, ``y`` ``[n]``.

    ``noise`` (relative to each variable's spread) breaks ties: with repeated
    values (a force at exactly zero out of contact) the k-th neighbour
    distance is 0 and the strict counts degenerate.
    """
    from scipy.special import digamma

    rng = np.random.default_rng(seed)
    x = np.asarray(x, dtype=np.float64)[:, None]
    y = np.asarray(y, dtype=np.float64)[:, None]
    n = len(x)
    if n <= k:
        raise ValueError(f"KSG with k = {k} needs more than {k} samples, got {n}")
    if noise > 0:
        x = x + noise * (np.std(x) or 1.0) * rng.standard_normal(x.shape)
        y = y + noise * (np.std(y) or 1.0) * rng.standard_normal(y.shape)
    dx = np.abs(x - x.T)
    dy = np.abs(y - y.T)
    dz = np.maximum(dx, dy)
    np.fill_diagonal(dz, np.inf)
    eps = np.partition(dz, k - 1, axis=1)[:, k - 1]
    np.fill_diagonal(dx, np.inf)
    np.fill_diagonal(dy, np.inf)
    nx = (dx < eps[:, None]).sum(1)
    ny = (dy < eps[:, None]).sum(1)
    return float(digamma(k) + digamma(n) - np.mean(digamma(nx + 1) + digamma(ny + 1)))


def ksg_mi_columns(x: np.ndarray, y: np.ndarray, k: int = KSG_K, seed: int = 0) -> float:
    """The mean over columns of the exact :func:`ksg_mi` of ``x``, ``y`` ``[n, d]``."""
    x, y = np.asarray(x), np.asarray(y)
    return float(np.mean([ksg_mi(x[:, j], y[:, j], k, seed=seed + j) for j in range(x.shape[1])]))


def soft_ksg_mi(x, y, k: int = KSG_K):
    """Differentiable KSG-1 estimate per column of ``x``, ``y`` ``[n, d]`` (torch), in nats."""
    import torch

    n = x.shape[0]
    dx = (x[:, None, :] - x[None, :, :]).abs()  # [n, n, d]
    dy = (y[:, None, :] - y[None, :, :]).abs()
    dz = torch.maximum(dx, dy)
    eye = torch.eye(n, dtype=torch.bool)[:, :, None]
    dz = dz.masked_fill(eye, float("inf"))
    eps = torch.topk(dz, k, dim=1, largest=False).values[:, -1:, :]  # [n, 1, d]
    tau = 0.1 * eps + 1e-9
    off = (~eye).to(x.dtype)
    nx = (torch.sigmoid((eps - dx) / tau) * off).sum(1)
    ny = (torch.sigmoid((eps - dy) / tau) * off).sum(1)
    const = float(torch.special.digamma(torch.tensor(float(k))) + torch.special.digamma(torch.tensor(float(n))))
    return const - (torch.special.digamma(nx + 1) + torch.special.digamma(ny + 1)).mean(0)


def _inputs(rec: Recording, side: str, inputs_by_side: dict | None):
    """``[(side, channel index)]`` of the LeFo input: own side first, then the other."""
    order = [side] + [s for s in rec.sides if s != side]
    picked = []
    for s in order:
        chans = rec.side(s).schema.names
        idx = range(len(chans)) if not inputs_by_side or s not in inputs_by_side else inputs_by_side[s]
        picked += [(s, int(i)) for i in sorted(idx)]
    return picked


def require_aligned(rec: Recording) -> None:
    """LeFo reads both sides' windows at once: their rows must be the same instants."""
    lengths = {s: len(t) for s, t in rec.sides.items()}
    if len(set(lengths.values())) > 1 or any(rec.gaps_of(s) for s in rec.sides):
        raise ValueError(f"LeFo needs both sides of {rec.name!r} on one gap-free time grid "
                         f"(rows per side {lengths}, gaps {dict((s, len(rec.gaps_of(s))) for s in rec.sides)})")


def _side_windows(rec: Recording, picked, rows: tuple[int, int], window: int, horizon: int, stride: int):
    """Inputs ``[k, W, n_in]`` (each side normalised by its training split), the own
    side's normalised targets ``[k, H, C]`` and the normalisations used, by the signal crate."""
    train, _, _ = split_rows(len(rec))
    xs, norms, target = [], {}, None
    for s in dict.fromkeys(side for side, _ in picked):
        trace = rec.side(s)
        norms[s] = Normalisation.fit(trace, *train)
        cols = [i for side, i in picked if side == s]
        x, y, _ = windows(trace, *rows, window, horizon, inputs=cols, stride=stride, normalisation=norms[s])
        xs.append(x)
        if target is None:
            target = y
    return np.concatenate(xs, axis=2), target, norms


def lefo_windows(rec: Recording, trained, start: int, stop: int, window: int, horizon: int) -> np.ndarray:
    """Evaluation inputs ``[k, W, n_in]`` for rows ``start..stop`` at stride ``horizon``."""
    x, _, _ = _side_windows(rec, trained.lefo_inputs, (start, stop), window, horizon, horizon)
    return x


def train_lefo(rec: Recording, side: str, config, own_inputs=None, other_inputs=None):
    """Train the LeFo predictor of ``side``; ``own_inputs`` restricts the own side (LeFo+SFV)."""
    from tqdm.auto import tqdm

    from tactile.models import build_model
    from tactile.train import TrainedModel, _torch_setup, make_optimiser

    torch = _torch_setup(config.threads, config.seed)
    rec.side(side)
    started = time.perf_counter()
    picked = _inputs(rec, side, None)
    # The SFV restriction picks the channels whose window the network reads.
    keep: dict[str, set[int] | None] = {side: None if own_inputs is None else {int(i) for i in own_inputs}}
    for s in rec.sides:
        if s != side:
            keep[s] = None if other_inputs is None else {int(i) for i in other_inputs}
    history_pos = [p for p, (s, i) in enumerate(picked) if (ks := keep[s]) is None or i in ks]
    if not history_pos:
        raise ValueError("LeFo needs at least one input channel with its window")
    require_aligned(rec)
    train, validation, _ = split_rows(len(rec))
    w, hz = config.window, config.horizon
    tx, ty, norms = _side_windows(rec, picked, train, w, hz, 1)
    if config.max_train_windows and len(tx) > config.max_train_windows:
        stride = math.ceil(len(tx) / config.max_train_windows)
        tx, ty = tx[::stride], ty[::stride]
    vx, vy, _ = _side_windows(rec, picked, validation, w, hz, hz)
    in_mean = np.array([norms[s].mean[i] for s, i in picked])
    in_std = np.array([norms[s].std[i] for s, i in picked])
    in_names = [f"{s}.{rec.side(s).schema.names[i]}" for s, i in picked]
    out_names = rec.side(side).schema.qualified_names
    own = [i for s, i in picked if s == side]
    hold_gp = WindowGp(own, len(out_names), hz)
    hold_gp.fit_scale(np.asarray(tx)[:, :, : len(own)], np.asarray(ty))
    history_names = [in_names[p] for p in history_pos]
    model = build_model(config.architecture, w, hz, in_names, out_names, dropout=config.dropout,
                        scale=hold_gp.scale, history=history_names)
    if config.lefo_game not in ("alternating", "weighted"):
        raise ValueError(f"unknown lefo_game {config.lefo_game!r}; expected alternating or weighted")
    game = config.lefo_game == "alternating"
    # The robot's optimiser (KL) and, in the game, the human's (MI), each with its own state.
    opt = make_optimiser(model, config)
    opt_mi = make_optimiser(model, config) if game else None
    f32 = torch.float32
    tx, ty = torch.tensor(np.asarray(tx), dtype=f32), torch.tensor(np.asarray(ty), dtype=f32)
    vx, vy = torch.tensor(np.asarray(vx), dtype=f32), torch.tensor(np.asarray(vy), dtype=f32)
    log_s0 = math.log(SENSOR_VAR)

    def kl(y, m, lv):
        return 0.5 * (lv - log_s0 + (SENSOR_VAR + (y - m) ** 2) / torch.exp(lv) - 1.0)

    def val_loss() -> float:
        model.eval()
        with torch.no_grad():
            m, lv = model(vx)
            return float(kl(vy, m, lv).mean())

    def step(optimiser, loss) -> None:
        optimiser.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
        optimiser.step()

    gen = torch.Generator().manual_seed(config.seed)
    batch = max(config.batch_size, GAME_BATCH if game else 2 * KSG_K + 2)
    if len(tx) < batch:
        raise ValueError(f"LeFo needs at least {batch} training windows per batch, got {len(tx)}")
    best = (val_loss(), {k: v.clone() for k, v in model.state_dict().items()})
    history = [{"epoch": 0, "train_loss": float("nan"), "val_jsd": best[0]}]
    stale = 0
    for epoch in tqdm(range(1, config.epochs + 1), desc=f"lefo {side} {config.architecture}",
                      disable=not config.progress, leave=False):
        model.train()
        order = torch.randperm(len(tx), generator=gen)
        total, kl_sum, mi_sum, exact, batches = 0.0, 0.0, 0.0, [], 0
        for i in range(0, len(order) - batch + 1, batch):
            idx = order[i : i + batch]
            yb = ty[idx]
            flat_y = yb.reshape(len(idx), -1)
            if game:
                # The robot's move: minimise its KL.
                m, lv = model(tx[idx])
                kl_loss = kl(yb, m, lv).mean()
                step(opt, kl_loss)
                # The human's move, against the robot's new predictor: maximise the MI.
                m, lv = model(tx[idx])
                mi = soft_ksg_mi(flat_y, m.reshape(len(idx), -1)).mean()
                assert opt_mi is not None
                step(opt_mi, -mi)
                exact.append(ksg_mi_columns(flat_y.numpy(), m.detach().reshape(len(idx), -1).numpy(),
                                            seed=batches))
                loss = kl_loss - MI_WEIGHT * mi
            else:
                m, lv = model(tx[idx])
                mi = soft_ksg_mi(flat_y, m.reshape(len(idx), -1)).mean()
                kl_loss = kl(yb, m, lv).mean()
                loss = kl_loss - MI_WEIGHT * mi
                step(opt, loss)
            total += float(loss.detach())
            kl_sum += float(kl_loss.detach())
            mi_sum += float(mi.detach())
            batches += 1
        val = val_loss()
        # The validation column holds the KL (LeFo has no oracle); the key is shared for reports.
        entry = {"epoch": epoch, "train_loss": total, "val_jsd": val, "kl": kl_sum / max(1, batches),
                 "mi_soft": mi_sum / max(1, batches)}
        if game:
            entry["ksg_exact"] = float(np.mean(exact)) if exact else float("nan")
        history.append(entry)
        if config.progress and game:
            tqdm.write(f"lefo {side} epoch {epoch}: KL {entry['kl']:.4f}, exact KSG {entry['ksg_exact']:.4f} nats, "
                       f"val KL {val:.4f}")
        if val < best[0] - 1e-6:
            best, stale = (val, {k: v.clone() for k, v in model.state_dict().items()}), 0
        else:
            stale += 1
            if stale >= config.patience:
                break
    model.load_state_dict(best[1])
    model.eval()
    trained = TrainedModel(
        model=model, config=config, side=side, channels=tuple(rec.side(side).schema.names),
        input_names=in_names, output_names=out_names, input_mean=in_mean,
        input_std=in_std, output_mean=norms[side].mean, output_std=norms[side].std,
        digest=data_digest(np.concatenate([t.data[train[0]:train[1]] for t in rec.sides.values()], axis=1)),
        schema=rec.side(side).schema.to_toml(), rate_hz=rec.rate_hz,
        history=history, train_seconds=time.perf_counter() - started, lefo_inputs=picked,
        history_names=history_names,
    )
    return trained
