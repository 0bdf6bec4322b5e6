"""The GP and Shapley parts of ``tactile._core`` in the shapes the training code uses.

Shapes: ``x`` is ``[n, d]`` float64, ``y`` is ``[n, p]`` float64. The GP has a
squared-exponential ARD kernel
``k(x, x') = s^2 exp(-1/2 sum_d (x_d - x'_d)^2 / l_d^2)``, Gaussian noise
``sigma_n^2``, zero prior mean, and all ``p`` outputs share the kernel, so
the posterior variance is one number per test point. There is no other
implementation: without the extension, importing this module fails naming it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tactile._core import GaussianProcess, Hyperparameters, SubsetScores

__all__ = [
    "GpHyper",
    "GpPosterior",
    "fit_gp",
    "optimise_gp",
    "shapley_values",
]


@dataclass
class GpHyper:
    """Hyperparameters of the SE-ARD GP (natural units, not logs)."""

    signal_variance: float
    noise_variance: float
    length_scales: np.ndarray = field(repr=False)

    def restrict(self, dims: np.ndarray) -> GpHyper:
        """The same kernel on a subset of input dimensions (ARD restriction)."""
        return GpHyper(self.signal_variance, self.noise_variance, self.length_scales[dims].copy())


class GpPosterior:
    """A fitted GP: :meth:`predict` gives the posterior mean ``[m, p]`` and variance ``[m]``.

    The variance is of the latent function plus the noise (the predictive
    distribution of a new observation).
    """

    def __init__(self, x: np.ndarray, y: np.ndarray, hyper: GpHyper) -> None:
        x = np.ascontiguousarray(x, dtype=np.float64)
        y = np.ascontiguousarray(y, dtype=np.float64)
        if x.ndim != 2 or y.ndim != 2 or x.shape[0] != y.shape[0]:
            raise ValueError(f"GP data shapes disagree: x {x.shape}, y {y.shape}")
        if x.shape[1] != len(hyper.length_scales):
            raise ValueError(
                f"GP input has {x.shape[1]} dims but {len(hyper.length_scales)} length scales"
            )
        self.hyper = hyper
        self._x = x
        self._rust = GaussianProcess.fit(x, y, _rust_hyper(hyper))

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.ascontiguousarray(x, dtype=np.float64)
        mean, std = self._rust.predict(x)
        # One shared kernel: the latent std is the same for every output column.
        return np.asarray(mean), np.asarray(std)[:, 0] ** 2 + self.hyper.noise_variance


def fit_gp(x: np.ndarray, y: np.ndarray, hyper: GpHyper) -> GpPosterior:
    """Condition the GP on ``(x, y)`` with fixed hyperparameters."""
    return GpPosterior(x, y, hyper)


def optimise_gp(x: np.ndarray, y: np.ndarray, restarts: int = 2, seed: int = 0,
                noise_floor: float | None = None) -> GpHyper:
    """Hyperparameters maximising the log marginal likelihood of ``(x, y)``.

    Bounded quasi-Newton (L-BFGS-B) on log-parameters from ``restarts`` starts.
    Inputs and targets are expected standardised (order-one scales).
    ``noise_floor`` is the lower bound of the noise variance (default 0.1,
    see ``_NV_BOUNDS``).
    """
    nv_bounds = _NV_BOUNDS if noise_floor is None else (float(noise_floor), _NV_BOUNDS[1])
    if not 0 < nv_bounds[0] < nv_bounds[1]:
        raise ValueError(f"noise_floor {noise_floor} must lie in (0, {_NV_BOUNDS[1]})")
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    d = x.shape[1]
    start = GpHyper(1.0, 0.1, np.full(d, math.sqrt(d)))
    gp, _ = GaussianProcess.optimise(
        x, y, _rust_hyper(start), restarts=restarts, seed=seed, max_iterations=_MAX_ITERATIONS,
        signal_variance_bounds=_SV_BOUNDS, length_scale_bounds=_LS_BOUNDS,
        noise_variance_bounds=nv_bounds,
    )
    h = gp.hyperparameters
    return GpHyper(float(h.signal_variance), float(h.noise_variance),
                   np.asarray(h.length_scales, dtype=np.float64))


def shapley_values(scores: np.ndarray, players: list[str]) -> np.ndarray:
    """Exact Shapley values from the table of all ``2^M`` subset scores.

    ``scores[mask]`` is v(S) for the subset whose bit ``i`` marks player ``i``.
    """
    scores = np.asarray(scores, dtype=np.float64)
    m = len(players)
    if scores.shape != (1 << m,):
        raise ValueError(f"need {1 << m} subset scores for {m} players, got {scores.shape}")
    return np.asarray(SubsetScores(players, scores).shapley().values)


_SV_BOUNDS = (1e-3, 1e2)
# Targets are standardised residuals (unit variance). With ~90 ARD length scales
# and a few hundred windows the likelihood otherwise prefers an interpolating,
# near-zero-noise fit that is overconfident and worse than the zero-order hold.
# Contact forces make it worse: out of contact the force and its residual are
# exactly zero, so the likelihood drives the noise to the bound although the
# force is noisy in contact (heteroscedastic noise). A floor of 0.1 says the GP
# explains at most 90 % of the residual variance; TrainConfig.noise_floor
# switches it off for the paper's methods.
_NV_BOUNDS = (1e-1, 1e1)
_LS_BOUNDS = (1e-2, 1e3)
_MAX_ITERATIONS = 50


def _rust_hyper(h: GpHyper):
    return Hyperparameters("squared-exponential", float(h.signal_variance),
                                 np.asarray(h.length_scales, dtype=np.float64), float(h.noise_variance))
