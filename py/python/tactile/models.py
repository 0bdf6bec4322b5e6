"""The paper's three predictor architectures, in PyTorch.

Every network maps a normalised window ``x`` of shape ``[batch, W, n_in]`` to a
Gaussian per output channel and horizon step: ``mean`` and ``log_var`` of shape
``[batch, H, n_out]``, in normalised units (see ``docs/bundle.md``).

- ``fc``: a fully connected network, 12 hidden layers x 100 ReLU units, dropout.
- ``resnet``: ResNet-32 as a residual MLP: a stem, 15 residual blocks of two
  linear layers each and the head make 32 weight layers; He (Kaiming)
  initialisation.
- ``lstm``: two stacked LSTM layers of 128 units and a dense linear head on the
  last hidden state. :class:`LstmStep` is the same network advanced one time
  step per call with the state ``(h, c)`` explicit, the form the gateway runs.

The window networks see the window relative to its last sample,
``x - x_last``, and the last sample itself clipped to +-3 (normalised): the
prediction is then invariant to slow drift of absolute positions, which can
carry a later part of a trace beyond the training range, while contact-dependent
levels (force) stay visible. The LSTM sees each step clipped to +-3.

**History channels (GP+SFV+, LeFo+SFV).** ``history`` names the input
channels whose *window* the network sees (the SFV selection); the others
enter with their last sample only, in two separate ways
(``tactile.train.TrainConfig``'s switches): ``last`` names the inputs whose
clipped last sample is among the window networks' features
(``last_sample_inputs``), ``hold`` those the skip below adds to their own
output (``hold_skip``), so an output channel SFV leaves out is predicted as
its own hold plus what the selected channels' histories say about its
change. The paper's GP+SFV has neither: its inputs are the selected
channels alone, and a dropped channel is predicted from them.

All three add a fixed skip from the last input sample to the mean of the
output channels that are also (held) inputs, so the head learns the change from the
last sample (zero output = zero-order hold). The skip is a constant selection
matrix, part of the exported graph.

Torch is imported here; import this module only when training.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

__all__ = [
    "ARCHITECTURES",
    "FcNet",
    "LstmNet",
    "LstmStep",
    "ResNetMlp",
    "build_model",
    "skip_matrix",
]

ARCHITECTURES = ("fc", "resnet", "lstm")

LOG_VAR_MIN = -14.0
LOG_VAR_MAX = 6.0
CLIP = 3.0


def _window_features(x: torch.Tensor, history: torch.Tensor | None,
                     last: torch.Tensor | None = None) -> torch.Tensor:
    """``[batch, W |history| + |last|]``: the history channels' window minus its last sample, and
    the clipped last sample of the ``last`` channels (every input when ``None``)."""
    rel = x - x[:, -1:, :]
    if history is not None:
        rel = torch.index_select(rel, 2, history)
    now = x[:, -1, :]
    if last is not None:
        now = torch.index_select(now, 1, last)
    return torch.cat([torch.flatten(rel, 1), torch.clamp(now, -CLIP, CLIP)], dim=1)


def _history_index(n_in: int, history: Sequence[int] | None) -> torch.Tensor | None:
    """The positions of the history channels among the inputs; ``None`` when they are all."""
    if history is None or list(history) == list(range(n_in)):
        return None
    idx = sorted(int(i) for i in history)
    if not idx or idx[0] < 0 or idx[-1] >= n_in or len(set(idx)) != len(idx):
        raise ValueError(f"history positions {list(history)} must be distinct, in 0..{n_in - 1}")
    return torch.tensor(idx, dtype=torch.int64)


def skip_matrix(input_channels: Sequence[str], output_channels: Sequence[str],
                hold: Sequence[str] | None = None) -> torch.Tensor:
    """``[n_in, n_out]`` 0/1 matrix: 1 where an output channel is that input channel
    (and among ``hold``, when given).

    Input and output normalisation of one channel use the same training-split
    statistics, so the last normalised input value is the zero-order hold of
    that output in normalised units.
    """
    s = torch.zeros(len(input_channels), len(output_channels))
    for j, name in enumerate(output_channels):
        if name in input_channels and (hold is None or name in hold):
            s[list(input_channels).index(name), j] = 1.0
    return s


class _GaussianHead(nn.Module):
    """Splits ``2 * H * n_out`` features into (mean, log_var), scales them, adds the skip.

    ``scale[h, c]`` is the training standard deviation of ``y[h, c]`` minus
    the skip (the oracle's residual scale): the head works in units of what
    is left to predict, so a narrow target (a position one step ahead) and a
    wide one (a force ten steps ahead) are equally well conditioned for the
    JSD, whose gradient vanishes once Q's mean is many of P's widths away.
    """

    def __init__(self, features: int, horizon: int, skip: torch.Tensor,
                 scale: torch.Tensor | None = None, init_gain: float = 0.1) -> None:
        super().__init__()
        self.horizon = horizon
        self.n_out = skip.shape[1]
        self.linear = nn.Linear(features, 2 * horizon * self.n_out)
        self.register_buffer("skip", skip.clone())
        scale = torch.ones(horizon, self.n_out) if scale is None else scale.clone().float()
        self.register_buffer("scale", scale)
        self.register_buffer("log_var_offset", 2.0 * torch.log(scale))
        # Start at the zero-order hold with unit variance: a sane point for SGD.
        nn.init.zeros_(self.linear.bias)
        with torch.no_grad():
            self.linear.weight.mul_(init_gain)

    def forward(self, z: torch.Tensor, last: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.linear(z).reshape(-1, 2, self.horizon, self.n_out)
        hold = (last @ self.skip).unsqueeze(1)
        mean = out[:, 0] * self.scale + hold
        log_var = torch.clamp(out[:, 1] + self.log_var_offset, LOG_VAR_MIN, LOG_VAR_MAX)
        return mean, log_var


class FcNet(nn.Module):
    """12 x 100 ReLU fully connected network with dropout."""

    def __init__(
        self,
        window: int,
        skip: torch.Tensor,
        horizon: int,
        layers: int = 12,
        width: int = 100,
        dropout: float = 0.1,
        scale: torch.Tensor | None = None,
        history: Sequence[int] | None = None,
        last: Sequence[int] | None = None,
    ) -> None:
        super().__init__()
        n_in = skip.shape[0]
        self.register_buffer("history", _history_index(n_in, history))
        self.register_buffer("last", _history_index(n_in, last))
        n_hist = n_in if self.history is None else len(self.history)
        n_last = n_in if self.last is None else len(self.last)
        blocks: list[nn.Module] = []
        features = window * n_hist + n_last
        for _ in range(layers):
            blocks += [nn.Linear(features, width), nn.ReLU(), nn.Dropout(dropout)]
            features = width
        self.body = nn.Sequential(*blocks)
        self.head = _GaussianHead(width, horizon, skip, scale)
        for m in self.body:
            if isinstance(m, nn.Linear):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
                nn.init.zeros_(m.bias)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.head(self.body(_window_features(x, self.history, self.last)), x[:, -1, :])


class _ResidualBlock(nn.Module):
    def __init__(self, width: int, dropout: float) -> None:
        super().__init__()
        self.fc1 = nn.Linear(width, width)
        self.fc2 = nn.Linear(width, width)
        self.drop = nn.Dropout(dropout)
        nn.init.kaiming_normal_(self.fc1.weight, nonlinearity="relu")
        nn.init.kaiming_normal_(self.fc2.weight, nonlinearity="relu")
        # Scaled second layer keeps the residual sum's variance bounded over 15 blocks.
        with torch.no_grad():
            self.fc2.weight.mul_(0.2)
        nn.init.zeros_(self.fc1.bias)
        nn.init.zeros_(self.fc2.bias)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return torch.relu(z + self.fc2(self.drop(torch.relu(self.fc1(z)))))


class ResNetMlp(nn.Module):
    """ResNet-32 as a residual MLP (stem + 15 two-layer blocks + head), He init."""

    def __init__(
        self,
        window: int,
        skip: torch.Tensor,
        horizon: int,
        blocks: int = 15,
        width: int = 64,
        dropout: float = 0.1,
        scale: torch.Tensor | None = None,
        history: Sequence[int] | None = None,
        last: Sequence[int] | None = None,
    ) -> None:
        super().__init__()
        n_in = skip.shape[0]
        self.register_buffer("history", _history_index(n_in, history))
        self.register_buffer("last", _history_index(n_in, last))
        n_hist = n_in if self.history is None else len(self.history)
        n_last = n_in if self.last is None else len(self.last)
        self.stem = nn.Linear(window * n_hist + n_last, width)
        nn.init.kaiming_normal_(self.stem.weight, nonlinearity="relu")
        nn.init.zeros_(self.stem.bias)
        self.blocks = nn.Sequential(*[_ResidualBlock(width, dropout) for _ in range(blocks)])
        self.head = _GaussianHead(width, horizon, skip, scale)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        z = torch.relu(self.stem(_window_features(x, self.history, self.last)))
        return self.head(self.blocks(z), x[:, -1, :])


def _lstm_input(x: torch.Tensor, history: torch.Tensor | None) -> torch.Tensor:
    """The history channels of each step, clipped to +-CLIP."""
    if history is not None:
        x = torch.index_select(x, 2, history)
    return torch.clamp(x, -CLIP, CLIP)


class LstmNet(nn.Module):
    """2 x 128 LSTM over the window, dense linear head on the last hidden state."""

    def __init__(
        self,
        window: int,
        skip: torch.Tensor,
        horizon: int,
        layers: int = 2,
        hidden: int = 128,
        dropout: float = 0.1,
        scale: torch.Tensor | None = None,
        history: Sequence[int] | None = None,
        last: Sequence[int] | None = None,
    ) -> None:
        super().__init__()
        del window, last  # the recurrence runs over any window length; it reads windows only
        self.layers = layers
        self.hidden = hidden
        n_in = skip.shape[0]
        self.register_buffer("history", _history_index(n_in, history))
        n_hist = n_in if self.history is None else len(self.history)
        self.lstm = nn.LSTM(n_hist, hidden, layers, batch_first=True, dropout=dropout)
        # LSTM hidden states are tanh-bounded and small at the start; a full-size
        # head keeps their gradient from vanishing under plain SGD.
        self.head = _GaussianHead(hidden, horizon, skip, scale, init_gain=1.0)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        y, _ = self.lstm(_lstm_input(x, self.history))
        return self.head(y[:, -1, :], x[:, -1, :])


class LstmStep(nn.Module):
    """One time step of :class:`LstmNet` with the state explicit (the streaming export)."""

    def __init__(self, net: LstmNet) -> None:
        super().__init__()
        self.lstm = net.lstm
        self.head = net.head
        self.history = net.history

    def forward(
        self, x: torch.Tensor, h0: torch.Tensor, c0: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        y, (h1, c1) = self.lstm(_lstm_input(x, self.history), (h0, c0))
        mean, log_var = self.head(y[:, -1, :], x[:, -1, :])
        return mean, log_var, h1, c1


def build_model(
    architecture: str,
    window: int,
    horizon: int,
    input_channels: Sequence[str],
    output_channels: Sequence[str],
    dropout: float = 0.1,
    scale=None,
    history: Sequence[str] | None = None,
    last: Sequence[str] | None = None,
    hold: Sequence[str] | None = None,
) -> nn.Module:
    """The network for ``architecture`` (one of :data:`ARCHITECTURES`).

    ``scale`` ``[horizon, n_out]`` is the residual scale of the head (see
    :class:`_GaussianHead`); ones when omitted. ``history`` names the input
    channels whose window the network sees (see the module docs); all of
    them when omitted. ``last`` names the inputs whose last sample is a
    feature of the window networks, ``hold`` those the skip holds (all
    inputs when omitted).
    """
    for what, names in (("history", history), ("last", last), ("hold", hold)):
        unknown = [h for h in names or () if h not in input_channels]
        if unknown:
            raise ValueError(f"{what} channels {unknown} are not among the inputs {list(input_channels)}")
    skip = skip_matrix(input_channels, output_channels, hold)
    positions = None if history is None else [list(input_channels).index(h) for h in history]
    last_pos = None if last is None else [list(input_channels).index(h) for h in last]
    scale = None if scale is None else torch.as_tensor(scale, dtype=torch.float32)
    kinds = {"fc": FcNet, "resnet": ResNetMlp, "lstm": LstmNet}
    if architecture not in kinds:
        raise ValueError(f"unknown architecture {architecture!r}; expected one of {ARCHITECTURES}")
    return kinds[architecture](window, skip, horizon, dropout=dropout, scale=scale, history=positions,
                               last=last_pos)
