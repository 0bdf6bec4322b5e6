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

Methods: ``zoh``, ``linear``, ``gp`` (online sliding-window GP), and the
network methods of :data:`tactile.train.METHODS` for each architecture and
seed: ``gp-sfv`` (SFV channels), ``gp-nn`` (all channels) and ``lefo`` as
the paper states them, their ``+`` variants, and ``lefo-sfv``
(:func:`tactile.train.method_config`). ``EvalOptions.overrides`` sets one
switch for every network method: an ablation of that switch.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from tactile._core import ChannelStats, Normalisation, score_forecasts, windows_between_gaps
from tactile.data import Recording, split_rows

if TYPE_CHECKING:
    from tactile.sfv import SubsetTable

__all__ = ["METHODS", "EvalOptions", "channel_metrics", "evaluate_recording", "nrmse_table", "read_rows",
           "write_rows"]

NN_METHODS = ("lefo", "lefo+", "lefo-sfv", "gp-nn", "gp-nn+", "gp-sfv", "gp-sfv+")
METHODS = ("zoh", "linear", "gp", *NN_METHODS)
FIELDS = ("trace", "side", "method", "arch", "seed", "channel", "horizon",
          "acc_rel", "acc_range", "rmse", "nrmse", "nlpd", "cov95", "n")


def channel_metrics(y: np.ndarray, y_hat: np.ndarray, var: np.ndarray | None,
                    stats: ChannelStats) -> dict[str, np.ndarray]:
    """Metrics ``[H, C]`` of predictions ``y_hat`` ``[k, H, C]`` of ``y`` (raw units), by the
    signal crate (``tactile._core.score_forecasts``, the gateway's own metrics).

    A channel constant on the training split (force in a free-air task) has no
    std: its NRMSE is NaN (undefined, left out of averages over channels)
    rather than infinite. RMSE still reports it.
    """
    report = score_forecasts(y, y_hat, stats, var)
    grid = cast(list, report["per_step_channel"])

    def pick(key: str) -> np.ndarray:
        return np.array([[np.nan if m[key] is None else m[key] for m in row] for row in grid], dtype=np.float64)
    out = {k: pick(k) for k in ("acc_rel", "acc_range", "rmse", "nrmse", "nlpd")}
    out["cov95"] = pick("coverage_95")
    out["nrmse"][~np.isfinite(out["nrmse"])] = np.nan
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
    # The SFV value function of the paper's gp-sfv ("trained", the paper's) and of the "+" methods.
    sfv_value: str = "trained"
    sfv_value_plus: str = "gp-scorer"
    threshold: float = 0.1
    # The "+" methods' selection keeps at least this many channels; the paper's: phi >= threshold alone.
    min_keep: int = 6
    threads: int = 1
    # TrainConfig fields set for every network method (e.g. {"optimizer": "adam"}): an ablation.
    overrides: dict = field(default_factory=dict)
    # Per "method/arch", the settings `tactile tune` chose on the validation split: TrainConfig
    # fields, and for the SFV methods `threshold` / `min_keep` of their selection.
    tuned: dict = field(default_factory=dict)
    # The network seeds are first_seed .. first_seed + seeds - 1; the deterministic methods'
    # rows carry first_seed (the simulator seed of a simulated trace), so rows pair by seed.
    first_seed: int = 0
    # Which split is scored: "test" (the evaluation, read once) or "validation" (tuning).
    part: str = "test"


@dataclass
class _Stream:
    """One side's evaluation windows: the test split at stride H, inputs normalised."""

    x: np.ndarray  # [k, W, C] normalised inputs
    truth: np.ndarray  # [k, H, C] raw targets
    start: int  # first row of the test split
    stop: int
    normaliser: Normalisation
    stats: ChannelStats
    norm: np.ndarray  # the whole side normalised, for the online GP's history
    origins: np.ndarray  # row of each window's first target


PARTS = ("validation", "test")
# What a tuned setting may name beyond TrainConfig's fields: the SFV selection's.
SELECTION_KEYS = ("threshold", "min_keep")


def _stream(rec: Recording, side: str, window: int, horizon: int, part: str = "test") -> _Stream:
    """The windows of ``part`` (:data:`PARTS`), whose history may reach back into the split before."""
    if part not in PARTS:
        raise ValueError(f"unknown split {part!r}; expected one of {PARTS}")
    trace = rec.side(side)
    train, validation, test = split_rows(len(trace))
    start, stop = validation if part == "validation" else test
    normaliser = Normalisation.fit(trace, *train)
    gaps = rec.gaps_of(side)
    x, _, rows, _ = windows_between_gaps(trace, start, stop, window, horizon, gaps, stride=horizon,
                                         normalisation=normaliser)
    _, truth, _, _ = windows_between_gaps(trace, start, stop, window, horizon, gaps, stride=horizon)
    norm = (trace.data - normaliser.mean) / normaliser.std
    return _Stream(x, truth, start, stop, normaliser, ChannelStats.from_trace(trace, *train), norm,
                   np.asarray(rows, dtype=np.int64))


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
    """All methods on every side of ``rec``, scored on ``opts.part`` (the test split unless
    tuning); returns metric rows and run information.

    ``selections`` maps a side to its SFV-selected channel indices; when
    absent they come from the value function ``opts.sfv_value`` (the paper's
    gp-sfv) or ``opts.sfv_value_plus`` (the ``+`` methods), with the
    threshold and ``min_keep`` that ``opts.tuned`` gives the method.
    """
    from tqdm.auto import tqdm

    from tactile.oracle import WindowGp, online_gp_forecast
    from tactile.train import method_config, prepare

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
        s = _stream(rec, side, w, hz, opts.part)
        y = s.truth
        chans = list(trace.schema.names)
        all_cols = list(range(len(chans)))

        def emit(method, arch, seed, mean_n, var_n):
            mean = mean_n * s.normaliser.std + s.normaliser.mean
            var = None if var_n is None else var_n * s.normaliser.std**2
            rows.extend(_rows(rec.name, side, method, arch, seed, chans,
                              channel_metrics(y, mean, var, s.stats), len(y)))

        x_all = s.x
        if "zoh" in methods:
            emit("zoh", "-", opts.first_seed, np.repeat(x_all[:, -1:, :], hz, 1), None)
        if "linear" in methods:
            slope = x_all[:, -1, :] - x_all[:, -2, :]
            steps = np.arange(1, hz + 1)[None, :, None]
            emit("linear", "-", opts.first_seed, x_all[:, -1:, :] + steps * slope[:, None, :], None)
        if "gp" in methods:
            t0 = time.perf_counter()
            data = prepare(rec, side, all_cols, w, hz, opts.max_train_windows)
            gp = WindowGp(all_cols, len(chans), hz)
            gp.fit_scale(data.train_x, data.train_y)
            gp.optimise(data.train_x, data.train_y, n_opt=opts.gp_n_opt, seed=0)
            out = online_gp_forecast(gp, s.norm, s.origins, w, history=opts.gp_history)
            side_info["gp_seconds"] = time.perf_counter() - t0
            emit("gp", "-", opts.first_seed, out.mean, out.var)
        table_cache: dict[str, SubsetTable] = {}

        def selection(method: str, settings: dict) -> list[int] | None:
            """The SFV channels of ``method`` (None for a method that reads every history)."""
            if method not in ("gp-sfv", "gp-sfv+", "lefo-sfv"):
                return None
            if side in selections:
                return list(selections[side])
            paper = method == "gp-sfv"
            value = opts.sfv_value if paper else opts.sfv_value_plus
            threshold = float(settings.get("threshold", opts.threshold))
            min_keep = None if paper else settings.get("min_keep", opts.min_keep)
            if value not in table_cache:
                t0 = time.perf_counter()
                table_cache[value] = _cached_table(value, rec, side, progress)
                side_info.setdefault("sfv_seconds", {})[value] = time.perf_counter() - t0
            from tactile.sfv import sfv_result

            res = sfv_result(table_cache[value], threshold, None if min_keep is None else int(min_keep))
            side_info.setdefault("sfv_results", {})[f"{value}, {res['rule']}"] = res
            # The report's SFV table and figure read the last selection of each kind.
            side_info["sfv_paper" if paper else "sfv"] = res
            return [chans.index(c) for c in res["selected"]]

        jobs = [(m, a, seed) for m in methods if m in NN_METHODS
                for a in opts.architectures for seed in range(opts.first_seed, opts.first_seed + opts.seeds)]
        for method, arch, seed in tqdm(jobs, desc=f"{rec.name} {side}", disable=not progress):
            settings = dict(opts.tuned.get(f"{method}/{arch}", {}))
            sel = selection(method, settings)
            train_settings = {k: v for k, v in settings.items() if k not in SELECTION_KEYS}
            cfg = method_config(method, **{**train_settings, **opts.overrides, "architecture": arch,
                                           "epochs": train_settings.get("epochs", opts.epochs),
                                           "seed": seed, "max_train_windows": opts.max_train_windows,
                                           "threads": opts.threads, "progress": False})
            mean_n, var_n, secs = _train_and_predict(rec, side, method, cfg, sel, s, w)
            side_info["train_seconds"].setdefault(f"{method}/{arch}", []).append(secs)
            if sel is not None:
                side_info.setdefault("selected_by_job", {})[f"{method}/{arch}"] = [chans[i] for i in sel]
                side_info["selected" if method != "gp-sfv" else "selected_paper"] = [chans[i] for i in sel]
            emit(method, arch, seed, mean_n, var_n)
    return rows, info


_TABLES: dict = {}


def _cached_table(value: str, rec: Recording, side: str, progress: bool) -> SubsetTable:
    """The SFV subset scores of one side (tuning trials and the evaluation share them)."""
    from tactile.data import data_digest
    from tactile.sfv import score_subsets

    key = (value, side, data_digest(rec.side(side).data))
    if key not in _TABLES:
        if len(_TABLES) >= 16:
            _TABLES.pop(next(iter(_TABLES)))
        _TABLES[key] = score_subsets(value, rec, side, progress=progress)
    return _TABLES[key]


def _train_and_predict(rec, side, method, cfg, selected, s: _Stream, window: int):
    from tactile.train import predict_normalised, train_gp_nn

    if method.startswith("gp-"):
        names = list(rec.side(side).schema.names)
        sfv = method.startswith("gp-sfv")
        trained = train_gp_nn(rec, side, list(range(len(names))), cfg, history=selected if sfv else None)
        # The paper's GP+SFV reads the selected channels only: give it those columns.
        cols = [names.index(q.split(".", 1)[1]) for q in trained.input_names]
        mean, var = predict_normalised(trained.model, s.x[:, :, cols])
        return mean, var, trained.train_seconds + trained.oracle_seconds
    from tactile.lefo import lefo_windows, train_lefo

    trained = train_lefo(rec, side, cfg, own_inputs=selected if method == "lefo-sfv" else None)
    x = lefo_windows(rec, trained, s.start, s.stop, window, cfg.horizon)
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


def nrmse_table(rows: list[dict]) -> str:
    """Markdown: per side and method (architecture), NRMSE per channel and its mean over
    channels, each averaged over horizons and seeds (the protocol's table)."""
    out = []
    for side in dict.fromkeys(r["side"] for r in rows):
        mine = [r for r in rows if r["side"] == side]
        chans = list(dict.fromkeys(r["channel"] for r in mine))
        out.append(f"{side} side ({len(chans)} channels; NRMSE, horizons 1..{max(r['horizon'] for r in mine)})\n")
        out.append("| method | " + " | ".join(chans) + " | mean |")
        out.append("|---" * (len(chans) + 2) + "|")
        for key in dict.fromkeys((r["method"], r["arch"]) for r in mine):
            cells = []
            for c in chans:
                v = [r["nrmse"] for r in mine if (r["method"], r["arch"]) == key and r["channel"] == c]
                cells.append(float(np.nanmean(v)) if np.isfinite(v).any() else float("nan"))
            name = key[0] if key[1] == "-" else f"{key[0]} ({key[1]})"
            mean = float(np.nanmean(cells)) if np.isfinite(cells).any() else float("nan")
            out.append(f"| {name} | " + " | ".join(f"{v:.3f}" for v in cells) + f" | {mean:.3f} |")
        out.append("")
    return "\n".join(out)
