"""Training a network to mimic the GP oracle with the Monte-Carlo JSD loss.

The pipeline (``paper.md``, method steps 1-2): chronological split, training
normalisation, windows of W = 10 selected channels, the oracle
(:class:`tactile.oracle.WindowGp`, subset of data) labels every training and
validation window with its posterior ``N(mu_P, sigma_P^2)``; the network is
trained on those labels only (it never sees a ground-truth target) with the
loss ``mean JSD(P_GP || Q_NN)`` of :func:`tactile.jsd.jsd_monte_carlo`, batch 32,
early-stopped on the validation JSD against the oracle, seeded, with a tqdm
bar and a checkpoint of the best epoch.

**Methods.** One vocabulary everywhere (CLI ``--method``,
:attr:`TrainConfig.method`, a bundle's ``training.method``, evaluation rows,
the report), see :data:`METHODS`. A name without ``+`` is the paper as it
states it (``paper.md``, "As the paper states it"); a ``+`` name is this
project's variant, which turns on every switch below. Each switch is a field
of :class:`TrainConfig` and a CLI flag, so an ablation can turn one on alone.
:func:`method_config` builds the configuration of a method.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tactile._core import Normalisation, windows_between_gaps
from tactile.data import Recording, data_digest, split_rows
from tactile.oracle import WindowGp

__all__ = ["METHODS", "PAPER_SWITCHES", "PLUS_SWITCHES", "Prepared", "TrainConfig", "TrainedModel",
           "gaussian_kl", "make_optimiser", "method_config", "prepare", "predict_normalised", "train_gp_nn"]

# The trainable methods: the paper's forms, this project's "+" forms, and LeFo+SFV.
METHODS = ("gp-sfv", "gp-sfv+", "gp-nn", "gp-nn+", "lefo", "lefo+", "lefo-sfv")


@dataclass
class TrainConfig:
    """Hyperparameters of one training run; the defaults are the paper as it states it.

    The switches (off in the paper's methods, on in the ``+`` methods, see
    :func:`method_config`):

    - ``hold_skip`` (GP+SFV, LeFo+SFV): the output channels SFV drops are
      predicted as their own zero-order hold plus a learnt change (the skip of
      :mod:`tactile.models` from their last sample). Off, the network reads
      only the selected channels and must predict a dropped channel from the
      others alone, with nothing that anchors it at its current value. The
      GP oracle's prior mean is the hold, so with the switch on the oracle
      reads the held channels' last sample too.
    - ``last_sample_inputs`` (GP+SFV, LeFo+SFV): the dropped channels' last
      sample is a network input (with the selected channels' windows): SFV
      decides which histories are worth reading, while the current value of a
      channel is on the gateway anyway. The LSTM reads windows only, so for
      it this switch changes nothing.
    - ``optimizer``: ``"sgd"`` is the paper's SGD (momentum 0.9, lr 0.01);
      ``"adam"`` (lr 1e-3) moves the head off the zero-order hold it starts
      at within a CPU budget of epochs, where SGD barely does.
    - ``kl_warmup_epochs``: the first epochs minimise the closed-form
      KL(P_GP || Q_NN) instead of the JSD. The JSD is bounded by ln 2 and its
      gradient vanishes once Q's mean sits many of P's (narrow) widths away,
      so a network started far from the oracle can stall; the KL keeps a
      gradient on the mean at any distance. Early stopping starts after them.
      0 is the paper's MC-JSD from the first epoch.
    - ``noise_floor``: the oracle's likelihood noise is bounded below by 0.1
      (standardised residual units; :mod:`tactile.oracle` says why: a
      single noise variance fitted to mostly exact-zero contact forces is
      overconfident). Off, the bound is 1e-6, i.e. none in effect.
    - ``dropout``: the paper trains with dropout but gives no rate; 0.1 is
      our choice for the paper's methods. The ``+`` methods use 0, since on
      these regression targets every dropout layer adds noise the JSD
      cannot average out.
    - ``lefo_game`` (LeFo): ``"alternating"`` is LeFo's min-max game (one
      step on the robot's utility, one on the human's, in turn, see
      :mod:`tactile.lefo`); ``"weighted"`` folds both into one weighted
      loss.
    """

    architecture: str = "fc"
    method: str = "gp-sfv"
    window: int = 10
    horizon: int = 10
    epochs: int = 40
    patience: int = 5
    lr: float | None = None
    momentum: float = 0.9
    optimizer: str = "sgd"
    batch_size: int = 32
    mc_samples: int = 16
    kl_warmup_epochs: int = 0
    dropout: float = 0.1
    hold_skip: bool = False
    last_sample_inputs: bool = False
    noise_floor: bool = False
    lefo_game: str = "alternating"
    seed: int = 0
    max_train_windows: int = 12000
    oracle_n_opt: int = 150
    oracle_n_cond: int = 800
    threads: int = 1
    checkpoint_dir: Path | None = None
    progress: bool = True
    command: str = ""


# The switches of the paper's methods and of the "+" methods (TrainConfig says what each does).
PAPER_SWITCHES: dict = {"hold_skip": False, "last_sample_inputs": False, "optimizer": "sgd",
                        "kl_warmup_epochs": 0, "noise_floor": False, "dropout": 0.1,
                        "lefo_game": "alternating"}
PLUS_SWITCHES: dict = {"hold_skip": True, "last_sample_inputs": True, "optimizer": "adam",
                       "kl_warmup_epochs": 2, "noise_floor": True, "dropout": 0.0,
                       "lefo_game": "weighted"}


def method_config(method: str, **overrides) -> TrainConfig:
    """The :class:`TrainConfig` of ``method`` (one of :data:`METHODS`), then ``overrides``.

    A paper method gets :data:`PAPER_SWITCHES`, a ``+`` method
    :data:`PLUS_SWITCHES`; ``lefo-sfv`` is LeFo+SFV as this project has
    trained it so far (the ``+`` switches, the weighted objective).
    Overrides that are ``None`` are left out, so CLI flags left unset keep
    the method's value.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    switches = PLUS_SWITCHES if method.endswith("+") or method == "lefo-sfv" else PAPER_SWITCHES
    fields = set(TrainConfig.__dataclass_fields__)
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(f"unknown TrainConfig fields {unknown}")
    values = {**switches, **{k: v for k, v in overrides.items() if v is not None}, "method": method}
    return TrainConfig(**values)


@dataclass
class Prepared:
    """One side's data, split, normalised and windowed by the signal crate."""

    side: str
    channels: tuple[str, ...]
    inputs: np.ndarray  # indices of the input channels in schema order
    normaliser: Normalisation
    split: tuple[tuple[int, int], tuple[int, int], tuple[int, int]]
    train_x: np.ndarray
    train_y: np.ndarray
    val_x: np.ndarray
    val_y: np.ndarray
    digest: str
    rate_hz: float = 1000.0
    dropped_for_gaps: int = 0

    @property
    def input_names(self) -> list[str]:
        return [f"{self.side}.{self.channels[i]}" for i in self.inputs]

    @property
    def output_names(self) -> list[str]:
        return [f"{self.side}.{c}" for c in self.channels]


def prepare(rec: Recording, side: str, inputs, window: int = 10, horizon: int = 10,
            max_train_windows: int | None = None) -> Prepared:
    """Split, normalise and window one side of ``rec`` with the input channel indices ``inputs``.

    The split, the training normalisation and the windows are the signal
    crate's; no window spans one of the recording's gaps.
    """
    trace = rec.side(side)
    train, validation, test = split_rows(len(trace))
    norm = Normalisation.fit(trace, *train)
    inputs = np.asarray(sorted(inputs), dtype=np.int64)
    if len(inputs) == 0:
        raise ValueError("at least one input channel is needed")
    gaps = rec.gaps_of(side)
    tx, ty, _, dropped_t = windows_between_gaps(trace, *train, window, horizon, gaps,
                                                inputs=[int(i) for i in inputs], normalisation=norm)
    if len(tx) == 0:
        raise ValueError(f"{rec.name} {side}: the training split ({train[1] - train[0]} rows) holds no "
                         f"window of {window} + {horizon} samples between gaps")
    if max_train_windows and len(tx) > max_train_windows:
        stride = math.ceil(len(tx) / max_train_windows)
        tx, ty = tx[::stride], ty[::stride]
    vx, vy, _, dropped_v = windows_between_gaps(trace, *validation, window, horizon, gaps,
                                                inputs=[int(i) for i in inputs], stride=horizon,
                                                normalisation=norm)
    return Prepared(side, tuple(trace.schema.names), inputs, norm, (train, validation, test),
                    np.ascontiguousarray(tx), np.ascontiguousarray(ty),
                    np.ascontiguousarray(vx), np.ascontiguousarray(vy),
                    data_digest(trace.data[train[0]:train[1]]), trace.rate_hz, dropped_t + dropped_v)


@dataclass
class TrainedModel:
    """A trained network and everything a bundle needs to describe it."""

    model: object
    config: TrainConfig
    side: str
    channels: tuple[str, ...]
    input_names: list[str]
    output_names: list[str]
    input_mean: np.ndarray
    input_std: np.ndarray
    output_mean: np.ndarray
    output_std: np.ndarray
    digest: str
    history: list[dict] = field(default_factory=list)
    train_seconds: float = 0.0
    oracle_seconds: float = 0.0
    lefo_inputs: list | None = None
    # The inputs whose window the network sees (the rest: their last sample); None = all.
    history_names: list[str] | None = None
    schema: str = ""  # the side's schema as TOML (a Schema does not pickle)
    dropped_for_gaps: int = 0  # training + validation windows cut because they spanned a gap
    rate_hz: float = 1000.0


def make_optimiser(model, config: TrainConfig, params=None):
    """``"sgd"``: the paper's SGD (momentum 0.9, lr 0.01); ``"adam"``: Adam (lr 1e-3).

    ``params`` (default: all of ``model``'s) are the parameters it steps.
    Plain SGD leaves the networks near their initialisation, the zero-order
    hold, within a CPU budget of epochs; Adam moves them within a few. The
    paper's methods use SGD; ``--optimizer adam`` on them is the ablation.
    """
    import torch

    kind = config.optimizer
    params = list(model.parameters()) if params is None else list(params)
    if kind == "sgd":
        return torch.optim.SGD(params, lr=config.lr or 0.01, momentum=config.momentum)
    if kind == "adam":
        return torch.optim.Adam(params, lr=config.lr or 1e-3)
    raise ValueError(f"unknown optimizer {config.optimizer!r}; expected sgd or adam")


def gaussian_kl(mu_p, log_var_p, mu_q, log_var_q):
    """Closed-form KL(P || Q) of univariate Gaussians, elementwise (nats)."""
    import torch

    return 0.5 * (log_var_q - log_var_p + (torch.exp(log_var_p) + (mu_p - mu_q) ** 2)
                  / torch.exp(log_var_q) - 1.0)


def _torch_setup(threads: int, seed: int):
    import torch

    torch.set_num_threads(max(1, threads))
    torch.manual_seed(seed)
    return torch


def predict_normalised(model, x: np.ndarray, batch: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """Network mean and variance ``[k, H, C]`` (normalised units) for windows ``x`` ``[k, W, n_in]``."""
    import torch

    model.eval()
    means, vars_ = [], []
    with torch.no_grad():
        for i in range(0, len(x), batch):
            m, lv = model(torch.tensor(np.asarray(x[i : i + batch]), dtype=torch.float32))
            means.append(m.double().numpy())
            vars_.append(torch.exp(lv).double().numpy())
    return np.concatenate(means), np.concatenate(vars_)


_ORACLES: dict = {}
# The oracle's lower bound on the likelihood noise with and without the noise-floor switch.
NOISE_FLOOR = 0.1
NO_NOISE_FLOOR = 1e-6


def _oracle(data: Prepared, config: TrainConfig, history=None):
    """The oracle and its labels; cached, since seeds and architectures share one oracle.

    ``history``: positions among the inputs whose window the oracle sees (all when ``None``).
    """
    key = (data.digest, tuple(data.inputs), None if history is None else tuple(history),
           config.window, config.horizon, config.oracle_n_opt, config.oracle_n_cond,
           config.max_train_windows, len(data.train_x), config.noise_floor)
    if key not in _ORACLES:
        gp = WindowGp(data.inputs, len(data.channels), config.horizon, history=history,
                      noise_floor=NOISE_FLOOR if config.noise_floor else NO_NOISE_FLOOR)
        gp.fit(data.train_x, data.train_y, n_opt=config.oracle_n_opt, n_cond=config.oracle_n_cond,
               seed=0)
        if len(_ORACLES) >= 8:
            _ORACLES.pop(next(iter(_ORACLES)))
        _ORACLES[key] = (gp, gp.predict(data.train_x), gp.predict(data.val_x))
    return _ORACLES[key]


def train_gp_nn(rec: Recording, side: str, inputs, config: TrainConfig,
                history=None) -> TrainedModel:
    """Train ``config.architecture`` on the GP oracle's posterior for one side of ``rec``.

    ``inputs`` are channel indices; ``history`` (a subset of them, all when
    ``None``) the channels whose whole window the network reads: the SFV
    selection of GP+SFV. What it does with the others is the switches':
    with neither ``config.hold_skip`` nor ``config.last_sample_inputs`` (the
    paper) the network reads the history channels only; ``last_sample_inputs``
    adds the others' last sample to its inputs, ``hold_skip`` predicts each of
    them as its hold plus a learnt change (:class:`TrainConfig`). The oracle
    sees the same channels.
    """
    from tqdm.auto import tqdm

    from tactile.jsd import jsd_monte_carlo
    from tactile.models import build_model

    torch = _torch_setup(config.threads, config.seed)
    if history is not None:
        missing = sorted(set(int(h) for h in history) - set(int(i) for i in inputs))
        if missing:
            raise ValueError(f"history channels {missing} are not among the inputs {sorted(inputs)}")
        if not (config.hold_skip or config.last_sample_inputs):
            # The paper's GP+SFV: the network input is the selected channels' windows alone.
            inputs, history = sorted(int(h) for h in history), None
    data = prepare(rec, side, inputs, config.window, config.horizon, config.max_train_windows)
    positions = None
    if history is not None:
        positions = [list(data.inputs).index(int(h)) for h in sorted(history)]
    history_names = [data.input_names[p] for p in positions] if positions else list(data.input_names)
    others = [n for n in data.input_names if n not in history_names]
    last_names = history_names + (others if config.last_sample_inputs else [])
    hold_names = history_names + (others if config.hold_skip else [])
    started = time.perf_counter()
    gp, train_labels, val_labels = _oracle(data, config, positions)
    oracle_seconds = time.perf_counter() - started

    model = build_model(config.architecture, config.window, config.horizon, data.input_names,
                        data.output_names, dropout=config.dropout, scale=gp.scale,
                        history=history_names, last=last_names, hold=hold_names)
    opt = make_optimiser(model, config)
    f32 = torch.float32
    tx = torch.as_tensor(data.train_x, dtype=f32)
    tmu = torch.as_tensor(train_labels.mean, dtype=f32)
    tlv = torch.log(torch.as_tensor(train_labels.var, dtype=f32))
    vx = torch.as_tensor(data.val_x, dtype=f32)
    vmu = torch.as_tensor(val_labels.mean, dtype=f32)
    vlv = torch.log(torch.as_tensor(val_labels.var, dtype=f32))
    gen = torch.Generator().manual_seed(config.seed)
    val_eps = torch.randn((64, *vmu.shape), generator=torch.Generator().manual_seed(config.seed + 1))

    def validation_loss() -> float:
        model.eval()
        with torch.no_grad():
            m, lv = model(vx)
            return float(jsd_monte_carlo(vmu, vlv, m, lv, eps=val_eps).mean())

    best = (validation_loss(), 0, {k: v.clone() for k, v in model.state_dict().items()})
    history = [{"epoch": 0, "train_jsd": float("nan"), "val_jsd": best[0]}]
    stale = 0
    bar = tqdm(range(1, config.epochs + 1), desc=f"{side} {config.architecture}",
               disable=not config.progress, leave=False)
    for epoch in bar:
        model.train()
        order = torch.randperm(len(tx), generator=gen)
        total, count = 0.0, 0
        for i in range(0, len(order), config.batch_size):
            b = order[i : i + config.batch_size]
            m, lv = model(tx[b])
            if epoch <= config.kl_warmup_epochs:
                loss = gaussian_kl(tmu[b], tlv[b], m, lv).mean()
            else:
                loss = jsd_monte_carlo(tmu[b], tlv[b], m, lv, samples=config.mc_samples,
                                       generator=gen).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(b)
            count += len(b)
        val = validation_loss()
        history.append({"epoch": epoch, "train_jsd": total / count, "val_jsd": val})
        if epoch <= config.kl_warmup_epochs:
            # Warm-up epochs minimise another loss; early stopping starts after them.
            best = (val, epoch, {k: v.clone() for k, v in model.state_dict().items()})
            continue
        bar.set_postfix(train=f"{total / count:.4f}", val=f"{val:.4f}")
        if val < best[0] - 1e-5:
            best = (val, epoch, {k: v.clone() for k, v in model.state_dict().items()})
            stale = 0
            if config.checkpoint_dir is not None:
                Path(config.checkpoint_dir).mkdir(parents=True, exist_ok=True)
                torch.save({"epoch": epoch, "model": best[2], "optimiser": opt.state_dict(),
                            "val_jsd": val}, Path(config.checkpoint_dir) / "checkpoint.pt")
        else:
            stale += 1
            if stale >= config.patience:
                break
    bar.close()
    model.load_state_dict(best[2])
    model.eval()
    norm = data.normaliser
    return TrainedModel(
        model=model, config=config, side=side, channels=data.channels,
        input_names=data.input_names, output_names=data.output_names,
        history_names=history_names,
        input_mean=norm.mean[data.inputs], input_std=norm.std[data.inputs],
        output_mean=norm.mean, output_std=norm.std, digest=data.digest, history=history,
        schema=rec.side(side).schema.to_toml(), rate_hz=data.rate_hz,
        dropped_for_gaps=data.dropped_for_gaps,
        train_seconds=time.perf_counter() - started - oracle_seconds, oracle_seconds=oracle_seconds,
    )
