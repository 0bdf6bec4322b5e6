"""``tactile tune``: every setting the protocol leaves open, chosen on the validation split.

The test split is read once, by :func:`tactile.evaluate.evaluate_recording`;
what it runs with comes from here. For each network method and architecture
the tuner starts from the method's configuration
(:func:`tactile.train.method_config`) and walks its grid one setting at a
time (coordinate search: each setting's candidates are tried with the best
values found so far for the others), training with the first network seed
and scoring on the validation split with the evaluation's own metric (NRMSE
per channel and horizon, averaged over the channels with a defined NRMSE and
horizons 1..H). Every trial is recorded with its score and time, and the
choice is the lowest score (ties keep the earlier, i.e. the method's own
value). Early stopping, inside each trial, also reads the validation split
(the JSD against the oracle).

What is tuned (:data:`GRIDS`):

- the paper's methods keep what the paper states (SGD, momentum 0.9,
  lr 0.01, batch 32, the MC-JSD from epoch 1, the SFV threshold 0.1) and
  tune what it leaves open: the dropout rate and the epoch budget;
- the ``+`` methods tune the learning rate, the epoch budget, the noise
  floor and the KL warm-up, and GP+SFV+ its selection (threshold and the
  minimum number of channels kept).

A switch's own effect is the ablation's (:mod:`tactile.results`), not a
tuning choice: the tuner never turns a switch of the paper's methods on.
"""

from __future__ import annotations

import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from tactile.data import Recording, data_digest, read_json_record
from tactile.evaluate import NN_METHODS, EvalOptions, evaluate_recording

__all__ = ["FORMAT", "GRIDS", "grid_for", "load_tuned", "tune_recording", "validation_score"]

FORMAT = "tactile.tune.v1"

# "epochs" stands for the epoch budget of the run and half of it (see grid_for).
_PAPER_GRID: dict[str, list] = {"dropout": [0.1, 0.0, 0.2], "epochs": [1.0, 0.5]}
_PLUS_GRID: dict[str, list] = {"lr": [1e-3, 3e-4, 3e-3], "epochs": [1.0, 0.5], "noise_floor": [True, False],
                               "kl_warmup_epochs": [2, 0]}
# Per method, each setting's candidates, the method's own value first.
GRIDS: dict[str, dict[str, list]] = {
    "gp-sfv": _PAPER_GRID, "gp-nn": _PAPER_GRID, "lefo": _PAPER_GRID,
    "gp-nn+": _PLUS_GRID, "lefo+": {k: v for k, v in _PLUS_GRID.items() if k != "noise_floor"},
    "gp-sfv+": {**_PLUS_GRID, "threshold": [0.1, 0.05], "min_keep": [6, 3]},
    "lefo-sfv": {k: v for k, v in _PLUS_GRID.items() if k != "noise_floor"},
}
# A budget for CI-sized runs: the first two candidates of each setting at most.
_QUICK_CANDIDATES = 2


def grid_for(method: str, epochs: int, quick: bool = False) -> dict[str, list]:
    """The settings and candidates tuned for ``method`` with an epoch budget of ``epochs``
    (the candidates are the budget and half of it); ``quick`` keeps two candidates of each."""
    if method not in GRIDS:
        raise ValueError(f"no tuning grid for {method!r}; expected one of {', '.join(GRIDS)}")
    grid = {k: v[:_QUICK_CANDIDATES] if quick else list(v) for k, v in GRIDS[method].items()}
    grid["epochs"] = list(dict.fromkeys(max(1, round(f * epochs)) for f in grid["epochs"]))
    return grid


def validation_score(rows: list[dict]) -> float:
    """Mean NRMSE over the channels with a defined NRMSE and over horizons (lower is better)."""
    values = np.array([r["nrmse"] for r in rows], dtype=np.float64)
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if len(finite) else math.inf


def tune_recording(rec: Recording, base: EvalOptions, methods: list[str] | None = None,
                   quick: bool = False, progress: bool = False) -> dict:
    """Tune every network method of ``methods`` (default ``base.methods``) per architecture.

    ``base`` gives the architectures, window sizes and budgets; its seeds and
    split are ignored (one seed, the validation split). Returns the record
    :func:`load_tuned` reads: ``choices["<method>/<arch>"]`` is the settings
    chosen, ``trials`` every trial in order.
    """
    wanted = [m for m in (methods or base.methods or list(NN_METHODS)) if m in NN_METHODS]
    started = time.perf_counter()
    trials: list[dict] = []
    choices: dict[str, dict] = {}
    for method in wanted:
        for arch in base.architectures:
            grid = grid_for(method, base.epochs, quick)
            chosen = {k: v[0] for k, v in grid.items()}
            scores: dict[str, float] = {}

            def trial(settings: dict) -> float:
                key = json.dumps(settings, sort_keys=True)
                if key not in scores:
                    t0 = time.perf_counter()
                    opts = EvalOptions(**{**vars(base), "methods": [method], "architectures": [arch],
                                          "seeds": 1, "part": "validation",
                                          "tuned": {f"{method}/{arch}": settings}})
                    rows, _ = evaluate_recording(rec, opts)
                    scores[key] = validation_score(rows)
                    trials.append({"method": method, "arch": arch, "settings": dict(settings),
                                   "val_nrmse": scores[key], "seconds": time.perf_counter() - t0})
                    if progress:
                        print(f"tune {method}/{arch} {settings}: validation NRMSE {scores[key]:.4f}")
                return scores[key]

            best = trial(chosen)
            for name, candidates in grid.items():
                for value in candidates[1:]:
                    score = trial({**chosen, name: value})
                    if score < best:
                        best, chosen = score, {**chosen, name: value}
            choices[f"{method}/{arch}"] = {"settings": chosen, "val_nrmse": best}
    return {"format": FORMAT, "trace": rec.name,
            "digest": {s: data_digest(t.data) for s, t in rec.sides.items()},
            "metric": "validation NRMSE, mean over channels and horizons",
            "seed": base.first_seed, "quick": quick, "choices": choices, "trials": trials,
            "seconds": time.perf_counter() - started, "machine": platform.platform()}


def load_tuned(path: str | Path, rec: Recording | None = None) -> dict[str, dict]:
    """The chosen settings per ``"method/arch"`` of a ``tactile tune`` record, for
    :attr:`tactile.evaluate.EvalOptions.tuned`; with ``rec``, the record must have been made on
    the same data (a ``ValueError`` otherwise: settings tuned on another trace would be used
    unseen)."""
    doc = read_json_record(path, FORMAT, "tuning record")
    if rec is not None:
        mine = {s: data_digest(t.data) for s, t in rec.sides.items()}
        if doc.get("digest") != mine:
            raise ValueError(f"{path}: tuned on other data ({doc.get('trace')!r}, digests "
                             f"{doc.get('digest')}), not on {rec.name!r} ({mine})")
    try:
        return {key: dict(choice["settings"]) for key, choice in doc["choices"].items()}
    except (KeyError, TypeError, AttributeError) as e:
        raise ValueError(f"{path}: `choices` lacks or mangles {e}") from e
