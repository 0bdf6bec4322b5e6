"""The GP oracle: a Gaussian process from a window of inputs to the next H samples.

Problem (all in training-split normalised units): the input is the window
``x`` ``[W, |S|]`` of the selected channels S, flattened to ``W |S|``
dimensions; the target is the next ``H`` samples of all C channels of the
side. The GP has the prior mean ``m(x)[h, c] = x_last[c]`` for c in S (the
zero-order hold) and 0 (the training mean) otherwise. The residual
``y - m(x)`` is scaled per (h, c) by its training standard deviation
``s[h, c]``, and one SE-ARD GP with shared hyperparameters models all ``H C``
scaled residuals (crates/gp's multi-output regression). Its posterior mean
``mu`` and variance ``v`` give

    mu_P[h, c] = m(x)[h, c] + s[h, c] mu[h, c],    sigma_P^2[h, c] = s[h, c]^2 v,

so the predictive spread grows with the horizon as the residual scale does.

History channels (GP+SFV+). With ``history`` set, only those inputs enter
the kernel with their whole window; the other inputs enter with their last
sample only, and the prior mean holds every input that is an output. The
GP+SFV+ oracle is this GP with all channels as inputs and the SFV selection
as history, so it sees what its network sees (``tactile.models``); the
paper's GP+SFV oracle reads the selected channels' windows alone.

Noise. With the noise-floor switch (``TrainConfig.noise_floor``, on in the
``+`` methods) the likelihood noise ``sigma_n^2`` of each GP is bounded below
by 0.1 (in units of the standardised residual; ``tactile.native._NV_BOUNDS``);
off, by 1e-6. The log marginal likelihood on a few hundred windows drives it
towards its bound: the SE-ARD kernel has ~90 length scales to interpolate
with, and a contact force is exactly zero out of contact (so is its residual
over the hold, for most windows) while it is noisy, with one-sample impact
spikes, in contact — heteroscedastic noise that a single ``sigma_n^2`` fitted
to mostly exact zeros underestimates, so the oracle becomes overconfident on
the forces. The floor is a regularisation of the hyperparameter fit, not of
the prior mean, and leaves the posterior formulas of paper.md eq. 3-4 as
they are.

A GP on all n ~ 10^4 training windows costs O(n^3). Two schemes:

- :meth:`WindowGp.fit` — **subset of data**: hyperparameters maximise the log
  marginal likelihood of ``n_opt`` random training windows; the posterior
  conditions on ``n_cond`` windows evenly spaced through the training split
  (O(n_cond^3) once, O(n_cond^2) per prediction). This is the oracle that
  labels every training window for the network.
- :func:`online_gp_forecast` — **sliding window**, the paper's online GP: on a
  stream, refit every H samples on the latest ``history`` windows whose
  targets have been received, then forecast the next H. This is the "GP"
  method in the evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tactile.native import GpHyper, GpPosterior, fit_gp, optimise_gp

__all__ = ["OracleLabels", "WindowGp", "online_gp_forecast"]


def _prior_mean(x: np.ndarray, inputs: np.ndarray, n_out: int, horizon: int) -> np.ndarray:
    """``m(x)`` ``[k, H, C]``: last input value for outputs that are inputs, else 0."""
    m = np.zeros((len(x), horizon, n_out))
    for j, c in enumerate(inputs):
        m[:, :, c] = x[:, -1, j][:, None]
    return m


@dataclass
class OracleLabels:
    """The oracle's posterior per window: ``mean``, ``var`` ``[k, H, C]`` (normalised units)."""

    mean: np.ndarray
    var: np.ndarray


class WindowGp:
    """SE-ARD GPs on windows of the channels ``inputs`` (indices into the side's channels).

    ``groups`` partitions the C output channels; each group has its own GP
    (own hyperparameters) over its ``H x |group|`` scaled residuals. The
    default is one GP per output channel, since position, velocity and force
    differ in smoothness and noise; ``groups=[range(C)]`` is one shared GP.
    """

    def __init__(self, inputs, n_out: int, horizon: int, groups=None, history=None,
                 noise_floor: float | None = None) -> None:
        # The lower bound of the likelihood noise (None: tactile.native's 0.1).
        self.noise_floor = noise_floor
        self.inputs = np.asarray(inputs, dtype=np.int64)
        # Positions (among ``inputs``) of the channels whose whole window the
        # GP sees; the others enter with their last sample only (see
        # tactile.models on history channels). ``None``: all of them.
        self.history: np.ndarray | None = None
        if history is not None and sorted(history) != list(range(len(self.inputs))):
            self.history = np.asarray(sorted(history), dtype=np.int64)
            self._last_only = np.setdiff1d(np.arange(len(self.inputs)), self.history)
        self.n_out = n_out
        self.horizon = horizon
        self.groups = [np.asarray(g, dtype=np.int64) for g in (groups or [[c] for c in range(n_out)])]
        self.hyper: list[GpHyper] | None = None
        self.scale: np.ndarray | None = None
        self._posterior: list[GpPosterior] | None = None

    def features(self, x: np.ndarray) -> np.ndarray:
        """Kernel inputs ``[k, d]`` of windows ``x`` ``[k, W, |inputs|]``."""
        if self.history is None:
            return x.reshape(len(x), -1)
        return np.concatenate([x[:, :, self.history].reshape(len(x), -1), x[:, -1, self._last_only]],
                              axis=1)

    def _residual(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return y - _prior_mean(x, self.inputs, self.n_out, self.horizon)

    def fit_scale(self, x: np.ndarray, y: np.ndarray) -> None:
        r = self._residual(x, y)
        s = r.reshape(len(r), -1).std(0)
        self.scale = np.where(s > 1e-9, s, 1.0).reshape(self.horizon, self.n_out)

    def _targets(self, x: np.ndarray, y: np.ndarray, g: np.ndarray) -> np.ndarray:
        assert self.scale is not None, "fit_scale comes first"
        z = self._residual(x, y)[:, :, g] / self.scale[:, g]
        return z.reshape(len(x), -1)

    def optimise(self, x: np.ndarray, y: np.ndarray, n_opt: int = 150, seed: int = 0) -> None:
        """Hyperparameters per group by the log marginal likelihood on ``n_opt`` random windows."""
        if self.scale is None:
            self.fit_scale(x, y)
        rng = np.random.default_rng(seed)
        idx = np.sort(rng.choice(len(x), size=min(n_opt, len(x)), replace=False))
        xs = self.features(x[idx])
        self.hyper = [
            optimise_gp(xs, self._targets(x[idx], y[idx], g), restarts=1, seed=seed,
                        noise_floor=self.noise_floor)
            for g in self.groups
        ]

    def condition(self, x: np.ndarray, y: np.ndarray) -> None:
        """Posterior given the windows ``x`` ``[k, W, |S|]`` and targets ``y`` ``[k, H, C]``."""
        if self.hyper is None or self.scale is None:
            raise RuntimeError("optimise() (or set hyper and scale) before condition()")
        flat = self.features(x)
        self._posterior = [
            fit_gp(flat, self._targets(x, y, g), h) for g, h in zip(self.groups, self.hyper)
        ]

    def fit(self, x: np.ndarray, y: np.ndarray, n_opt: int = 150, n_cond: int = 800,
            seed: int = 0) -> WindowGp:
        """Subset-of-data fit: LML on ``n_opt`` random windows, condition on ``n_cond`` spaced ones."""
        self.fit_scale(x, y)
        self.optimise(x, y, n_opt=n_opt, seed=seed)
        idx = np.unique(np.linspace(0, len(x) - 1, num=min(n_cond, len(x))).round().astype(int))
        self.condition(x[idx], y[idx])
        return self

    def predict(self, x: np.ndarray, batch: int = 4096) -> OracleLabels:
        """Posterior ``mean``, ``var`` ``[k, H, C]`` for windows ``x`` ``[k, W, |S|]``."""
        if self._posterior is None:
            raise RuntimeError("condition() or fit() before predict()")
        mean = np.empty((len(x), self.horizon, self.n_out))
        var = np.empty_like(mean)
        for i in range(0, len(x), batch):
            xb = x[i : i + batch]
            mean[i : i + batch] = _prior_mean(xb, self.inputs, self.n_out, self.horizon)
            flat = self.features(xb)
            assert self.scale is not None and self._posterior is not None, "fit comes first"
            for g, post in zip(self.groups, self._posterior):
                mu, v = post.predict(flat)
                s = self.scale[:, g]
                mean[i : i + batch][:, :, g] += mu.reshape(len(xb), self.horizon, len(g)) * s
                var[i : i + batch][:, :, g] = v[:, None, None] * s[None] ** 2
        return OracleLabels(mean, var)


def online_gp_forecast(gp: WindowGp, stream: np.ndarray, starts: np.ndarray, window: int,
                       history: int = 200) -> OracleLabels:
    """The paper's online GP on a normalised ``[n, C]`` stream.

    For each forecast origin ``t`` in ``starts`` (the input window is rows
    ``t-W .. t``) the GP conditions on the latest ``history`` windows whose
    H targets all precede ``t``, with ``gp``'s hyperparameters, and forecasts
    rows ``t .. t+H``. Origins are expected H apart (one refit per block).
    """
    h = gp.horizon
    sel = gp.inputs
    means = np.empty((len(starts), h, gp.n_out))
    vars_ = np.empty_like(means)
    for k, t in enumerate(starts):
        first = max(0, t - h - window - history + 1)
        last = t - h - window  # last window whose targets end at row t - 1
        if last - first < 8:
            raise ValueError(f"forecast origin {t} has fewer than 8 history windows")
        origins = np.arange(first, last + 1)
        xs = np.stack([stream[o : o + window][:, sel] for o in origins])
        ys = np.stack([stream[o + window : o + window + h] for o in origins])
        gp.condition(xs, ys)
        out = gp.predict(stream[t - window : t][None, :, sel])
        means[k], vars_[k] = out.mean[0], out.var[0]
    return OracleLabels(means, vars_)
