"""Traces, the chronological split, normalisation and training windows.

A *trace* here is a :class:`SideTrace` per side: ``values`` ``[n, C]`` float64
sampled at 1 kHz with channel names in schema order (the paper's 9 channels
``p_x p_y p_z v_x v_y v_z f_x f_y f_z`` by default). A :class:`Recording`
holds the operator side and, when the source has one, the robot side.

The protocol (``paper.md``): chronological split 70 / 15 / 15 % into train,
validation and test; normalisation statistics from the training split only;
windows of W past samples predict the next H samples.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "CHANNELS",
    "SIDES",
    "TASKS",
    "Normaliser",
    "Recording",
    "SideTrace",
    "Split",
    "data_digest",
    "load_recording",
    "paper_schema",
    "qualified",
    "real_trace_path",
    "simulate",
    "split_chronological",
    "windows",
]

CHANNELS = ("p_x", "p_y", "p_z", "v_x", "v_y", "v_z", "f_x", "f_y", "f_z")
SIDES = ("operator", "robot")
TASKS = (
    "drag-max-stiffness-y",
    "horizontal-movement-fast",
    "horizontal-movement-slow",
    "tap-and-hold-max-stiffness-z-fast",
    "tap-and-hold-max-stiffness-z-slow",
    "tapping-max-stiffness-y-z",
    "tapping-max-stiffness-z",
)

_TITLES = {
    "drag-max-stiffness-y": "Drag Max Stiffness Y",
    "horizontal-movement-fast": "Horizontal Movement Fast",
    "horizontal-movement-slow": "Horizontal Movement Slow",
    "tap-and-hold-max-stiffness-z-fast": "Tap and Hold Max Stiffness Z Fast",
    "tap-and-hold-max-stiffness-z-slow": "Tap and Hold Max Stiffness Z Slow",
    "tapping-max-stiffness-y-z": "Tapping Max Stiffness Y-Z",
    "tapping-max-stiffness-z": "Tapping Max Stiffness Z",
}

_KIND = {"p": ("position", "m", 10.0), "v": ("velocity", "m/s", 100.0), "f": ("force", "N", 100.0)}


def paper_schema(side: str) -> dict:
    """The serde form of ``tactile_signal::Schema::paper_default(side)``."""
    if side not in SIDES:
        raise ValueError(f"unknown side {side!r}; expected one of {SIDES}")
    channels = []
    for name in CHANNELS:
        kind, unit, limit = _KIND[name[0]]
        channels.append({"name": name, "kind": kind, "axis": name[2:], "unit": unit, "limit": limit})
    return {"side": side, "channels": channels}


def qualified(side: str, channels) -> list[str]:
    """``"operator.p_x"`` style names."""
    return [f"{side}.{c}" for c in channels]


@dataclass
class SideTrace:
    """One side's samples: ``values[n, C]`` (float64) at ``rate_hz``."""

    side: str
    channels: tuple[str, ...]
    values: np.ndarray
    rate_hz: float = 1000.0

    def __post_init__(self) -> None:
        self.values = np.ascontiguousarray(self.values, dtype=np.float64)
        if self.values.ndim != 2 or self.values.shape[1] != len(self.channels):
            raise ValueError(
                f"{self.side} trace has shape {self.values.shape} for {len(self.channels)} channels"
            )
        if not np.isfinite(self.values).all():
            row = int(np.argwhere(~np.isfinite(self.values))[0, 0])
            raise ValueError(f"{self.side} trace has a non-finite value at row {row}")


@dataclass
class Recording:
    """A named recording: the operator side and, where the source has it, the robot side."""

    name: str
    sides: dict[str, SideTrace]

    def __len__(self) -> int:
        return min(len(t.values) for t in self.sides.values())


def real_trace_path() -> Path:
    """``<repo>/../shared/data/iotactilesim/sDB.txt`` (the real trace; never copied)."""
    return Path(__file__).resolve().parents[3].parent / "shared" / "data" / "iotactilesim" / "sDB.txt"


def _load_sdb(path: Path) -> Recording:
    """IoTactileSim ``sDB.txt``: ``time SF_x SF_y SF_z MV_x MV_y MV_z MP_x MP_y MP_z``."""
    from tactile import native

    if native._has("read_iotactilesim"):
        try:
            trace = native._core.read_iotactilesim(path)
        except native._core.TactileError as e:
            raise ValueError(f"{path}: {e}") from e
        return Recording(path.stem, {"operator": SideTrace("operator", CHANNELS, trace.data)})
    try:
        with open(path, encoding="utf-8") as f:
            header = f.readline().split()
            table = np.loadtxt(f, dtype=np.float64)
    except OSError as e:
        raise ValueError(f"{path}: cannot read: {e.strerror}") from e
    except ValueError as e:
        raise ValueError(f"{path}: not a numeric tab-separated table: {e}") from e
    want = ["MP_x", "MP_y", "MP_z", "MV_x", "MV_y", "MV_z", "SF_x", "SF_y", "SF_z"]
    missing = [c for c in want if c not in header]
    if missing:
        raise ValueError(f"{path}: header lacks columns {missing} (header: {header})")
    cols = [header.index(c) for c in want]
    side = SideTrace("operator", CHANNELS, table[:, cols])
    return Recording(path.stem, {"operator": side})


def load_recording(path: str | Path) -> Recording:
    """Load a trace file: IoTactileSim ``.txt``, an ``.npz`` written by ``tactile simulate``/``import``."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such file")
    if path.suffix == ".npz":
        try:
            z = np.load(path)
        except (OSError, ValueError) as e:
            raise ValueError(f"{path}: not a tactile .npz recording: {e}") from e
        sides = {s: SideTrace(s, CHANNELS, z[s]) for s in SIDES if s in z.files}
        if not sides:
            raise ValueError(f"{path}: holds neither an 'operator' nor a 'robot' array")
        return Recording(path.stem, sides)
    return _load_sdb(path)


def save_recording(rec: Recording, path: str | Path) -> None:
    """Write ``rec`` as an ``.npz`` with one ``[n, 9]`` array per side."""
    np.savez_compressed(Path(path), **{s: t.values for s, t in rec.sides.items()})


@dataclass
class Split:
    """Chronological train / validation / test rows of one array."""

    train: np.ndarray
    validation: np.ndarray
    test: np.ndarray


def split_chronological(values: np.ndarray, train: float = 0.70, validation: float = 0.15) -> Split:
    """The protocol's 70 / 15 / 15 % split, in time order (no shuffling)."""
    n = len(values)
    a = int(round(n * train))
    b = int(round(n * (train + validation)))
    return Split(values[:a], values[a:b], values[b:])


@dataclass
class Normaliser:
    """Per-channel mean and standard deviation from the training split."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, train: np.ndarray) -> Normaliser:
        mean = train.mean(0)
        std = train.std(0)
        # A channel constant on the training split (e.g. zero force) keeps unit scale.
        std = np.where(std > 1e-9 * np.maximum(1.0, np.abs(mean)), std, 1.0)
        return cls(mean, std)

    def apply(self, x: np.ndarray) -> np.ndarray:
        return (x - self.mean) / self.std

    def invert(self, z: np.ndarray) -> np.ndarray:
        return z * self.std + self.mean


def windows(values: np.ndarray, window: int, horizon: int, stride: int = 1):
    """All ``(input [k, W, C], target [k, H, C])`` pairs of a ``[n, C]`` array.

    Window ``i`` covers rows ``i*stride .. i*stride + W`` and its target the
    next ``H`` rows. Zero-copy views where the stride allows.
    """
    n = len(values)
    count = (n - window - horizon) // stride + 1
    if count < 1:
        raise ValueError(f"{n} rows are too few for window {window} + horizon {horizon}")
    view = np.lib.stride_tricks.sliding_window_view(values, window + horizon, axis=0)
    view = view[: count * stride : stride].transpose(0, 2, 1)
    return view[:, :window], view[:, window:]


def data_digest(values: np.ndarray) -> str:
    """``sha256:<hex>`` of the float64 row-major bytes (the bundle's ``data_digest``)."""
    return "sha256:" + hashlib.sha256(np.ascontiguousarray(values, dtype="<f8").tobytes()).hexdigest()


def simulate(task: str, seconds: float = 20.0, seed: int = 0) -> Recording:
    """Simulate one of the seven tasks at 1 kHz, operator and robot sides.

    Uses the Rust simulator of crates/signal when the extension exports it,
    otherwise the interim model below (a smooth human trajectory, a robot
    tracking it through 5 ms of delay with a PD loop, a stiff virtual wall
    rendering contact force on both sides).
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {TASKS}")
    if seconds <= 0.1:
        raise ValueError(f"seconds must be > 0.1, got {seconds}")
    from tactile import native

    if native._has("simulate"):
        sim = native._core.simulate(_TITLES[task], seconds, seed)
        return Recording(task, {"operator": SideTrace("operator", CHANNELS, sim.operator.data),
                                "robot": SideTrace("robot", CHANNELS, sim.robot.data)})
    return _interim_simulate(task, seconds, seed)


def _smooth_noise(rng, n: int, dt: float, bandwidth_hz: float, scale: float) -> np.ndarray:
    """Band-limited noise: white noise through a 2nd-order low-pass, unit-ish std times scale."""
    a = math.exp(-2.0 * math.pi * bandwidth_hz * dt)
    w = rng.normal(size=n)
    out = np.empty(n)
    s1 = s2 = 0.0
    for i in range(n):
        s1 = a * s1 + (1 - a) * w[i]
        s2 = a * s2 + (1 - a) * s1
        out[i] = s2
    sd = out.std() or 1.0
    return scale * out / sd


def _interim_simulate(task: str, seconds: float, seed: int) -> Recording:
    rng = np.random.default_rng([seed, TASKS.index(task)])
    dt = 1e-3
    n = int(round(seconds / dt))
    t = np.arange(n) * dt
    fast = task.endswith("fast") or task.startswith("tapping")
    rate = 1.6 if fast else 0.5
    rate *= 1.0 + 0.1 * rng.standard_normal()
    # Operator hand trajectory (metres): slow drift plus a task pattern.
    ref = np.stack([_smooth_noise(rng, n, dt, 0.3, 0.01) for _ in range(3)], axis=1)
    wall = {"y": None, "z": None}
    phase = 2 * math.pi * rate * t + rng.uniform(0, 2 * math.pi)
    if task.startswith("horizontal-movement"):
        ref[:, 0] += 0.05 * np.sin(phase)
        ref[:, 1] += 0.01 * np.sin(0.5 * phase)
    elif task == "drag-max-stiffness-y":
        wall["y"] = 0.0
        ref[:, 0] += 0.04 * np.sin(phase)
        ref[:, 1] = -0.004 + 0.002 * np.sin(0.7 * phase) + 0.3 * ref[:, 1]
    elif task.startswith("tap-and-hold"):
        wall["z"] = 0.0
        # Press (below the wall), hold, release: a smoothed square wave.
        press = np.tanh(4.0 * np.sin(phase))
        ref[:, 2] = 0.01 - 0.014 * (press + 1) / 2 + 0.3 * ref[:, 2]
    elif task == "tapping-max-stiffness-z":
        wall["z"] = 0.0
        ref[:, 2] = 0.006 - 0.009 * np.maximum(np.sin(phase), 0.0) ** 2 + 0.2 * ref[:, 2]
    else:  # tapping-max-stiffness-y-z
        wall["y"] = wall["z"] = 0.0
        ref[:, 1] = 0.006 - 0.009 * np.maximum(np.sin(phase), 0.0) ** 2 + 0.2 * ref[:, 1]
        ref[:, 2] = 0.006 - 0.009 * np.maximum(np.sin(phase + math.pi), 0.0) ** 2 + 0.2 * ref[:, 2]
    stiffness, damping = 2000.0, 5.0  # N/m, N s/m: a "max stiffness" rendered wall
    delay = 5  # samples of network delay operator -> robot and back
    kp, kd, mass = 400.0, 40.0, 0.2
    rob_p = np.zeros((n, 3))
    rob_v = np.zeros((n, 3))
    rob_f = np.zeros((n, 3))
    p = ref[0].copy()
    v = np.zeros(3)
    for i in range(n):
        target = ref[max(i - delay, 0)]
        contact = np.zeros(3)
        for axis, key in ((1, "y"), (2, "z")):
            if wall[key] is not None and p[axis] < wall[key]:
                contact[axis] = -stiffness * (p[axis] - wall[key]) - damping * v[axis]
                contact[axis] = max(contact[axis], 0.0)
        acc = (kp * (target - p) - kd * v + contact) / mass
        v = v + dt * acc
        p = p + dt * v
        rob_p[i], rob_v[i], rob_f[i] = p, v, contact
    op_p = ref
    op_v = np.gradient(op_p, dt, axis=0)
    # The operator feels the robot's contact force after the return delay.
    op_f = np.vstack([np.zeros((delay, 3)), rob_f[:-delay]])
    op_f = op_f + rng.normal(0, 0.02, size=op_f.shape)
    rob_f = rob_f + rng.normal(0, 0.02, size=rob_f.shape)
    op_p = np.round(op_p + rng.normal(0, 2e-6, size=op_p.shape), 6)
    op = np.hstack([op_p, op_v, op_f])
    rb = np.hstack([rob_p, rob_v, rob_f])
    return Recording(task, {"operator": SideTrace("operator", CHANNELS, op),
                            "robot": SideTrace("robot", CHANNELS, rb)})
