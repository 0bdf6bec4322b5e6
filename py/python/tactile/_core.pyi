"""Type stubs of ``tactile._core``, the Rust extension behind ``tactile``.

Every array is float64. Shapes use n (training samples), d (input dimension),
p (outputs), m (test points).
"""

import os
from collections.abc import Callable, Sequence
from typing import Literal, Protocol, TypedDict, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PAPER_THRESHOLD",
    "BanzhafValues",
    "Channel",
    "ChannelStats",
    "FormatError",
    "GaussianProcess",
    "GpError",
    "Hyperparameters",
    "Impairment",
    "ImpairmentError",
    "MetricsError",
    "Normalisation",
    "OnlineGaussianProcess",
    "OptimiseReport",
    "Recording",
    "RecordingError",
    "SampledShapley",
    "Schedule",
    "Schema",
    "SchemaError",
    "Selection",
    "SfvError",
    "ShapleyValues",
    "SimConfig",
    "SimError",
    "Simulation",
    "SubsetScores",
    "TactileError",
    "Trace",
    "TraceError",
    "TracePair",
    "WindowError",
    "chronological_split",
    "detect_format",
    "evaluate_all",
    "read_client_server",
    "read_delimited",
    "read_delimited_with_gaps",
    "read_iotactilesim",
    "read_npy",
    "read_recording",
    "sample_permutations",
    "score_forecasts",
    "simulate",
    "supervised",
    "tasks",
    "windows",
    "windows_between_gaps",
    "write_client_server",
    "write_delimited",
    "write_npy",
    "write_paper_csv",
]

__version__: str

class TactileError(Exception):
    """Base class of every error raised by tactile's Rust core."""

class GpError(TactileError):
    """A Gaussian-process fit, update or prediction failed."""

class SfvError(TactileError):
    """A Shapley computation got invalid input or its scoring oracle failed."""

class SchemaError(TactileError):
    """A channel schema is invalid or cannot be read (names the field or file)."""

class TraceError(TactileError):
    """A trace cannot be built or read (names the file, line and column)."""

class SimError(TactileError):
    """The simulator's configuration is invalid or its loop went unstable."""

class ImpairmentError(TactileError):
    """A network-impairment configuration is invalid or cannot be read."""

class FormatError(TraceError):
    """A trace file cannot be read or written (names the file, line and column)."""

class RecordingError(TactileError):
    """An MCAP recording cannot be read (names the file, topic and message)."""

class WindowError(TactileError):
    """Supervised windows, a split or a normalisation cannot be built."""

class MetricsError(TactileError):
    """Predictions cannot be scored."""

# ---- tactile-gp ---------------------------------------------------------------------

@final
class Hyperparameters:
    """Kernel hyperparameters in natural units; validated when a model is fitted."""

    def __new__(
        cls,
        kernel: str,
        signal_variance: float,
        length_scales: ArrayLike,
        noise_variance: float,
    ) -> Hyperparameters: ...
    @staticmethod
    def from_log_vector(kernel: str, theta: ArrayLike) -> Hyperparameters:
        """From ``theta = [ln sigma_f^2, ln l_1, ..., ln l_m, ln sigma_n^2]``, shape (m + 2,)."""
    @staticmethod
    def from_json(text: str) -> Hyperparameters: ...
    def to_json(self) -> str: ...
    def to_log_vector(self) -> NDArray[np.float64]:
        """``theta``, shape (m + 2,)."""
    @property
    def kernel(self) -> str:
        """``"squared-exponential"``, ``"matern32"`` or ``"matern52"``."""
    @property
    def signal_variance(self) -> float: ...
    @property
    def noise_variance(self) -> float: ...
    @property
    def length_scales(self) -> NDArray[np.float64]:
        """Shape (1,) (isotropic) or (d,) (ARD)."""
    def __repr__(self) -> str: ...
    def __eq__(self, other: object) -> bool: ...

@final
class OptimiseReport:
    """What each start of the marginal-likelihood optimisation did."""

    @property
    def best(self) -> int: ...
    @property
    def starts(self) -> int: ...
    @property
    def log_marginal_likelihoods(self) -> NDArray[np.float64]:
        """Shape (starts,)."""
    @property
    def initial_thetas(self) -> NDArray[np.float64]:
        """Shape (starts, m + 2)."""
    @property
    def thetas(self) -> NDArray[np.float64]:
        """Shape (starts, m + 2)."""
    @property
    def iterations(self) -> list[int]: ...
    @property
    def evaluations(self) -> list[int]: ...
    @property
    def converged(self) -> list[bool]: ...
    def __repr__(self) -> str: ...

@final
class GaussianProcess:
    """A multi-output GP posterior over a fixed training set (x: (n, d), y: (n, p))."""

    @staticmethod
    def fit(
        x: ArrayLike,
        y: ArrayLike,
        hyperparameters: Hyperparameters,
        *,
        standardise: bool = False,
    ) -> GaussianProcess: ...
    @staticmethod
    def optimise(
        x: ArrayLike,
        y: ArrayLike,
        initial: Hyperparameters,
        *,
        standardise: bool = False,
        restarts: int = 2,
        seed: int = 0,
        max_iterations: int = 200,
        gradient_tolerance: float = 1e-5,
        relative_tolerance: float = 1e-10,
        signal_variance_bounds: tuple[float, float] = (1e-5, 1e5),
        length_scale_bounds: tuple[float, float] = (1e-5, 1e5),
        noise_variance_bounds: tuple[float, float] = (1e-8, 1e5),
    ) -> tuple[GaussianProcess, OptimiseReport]: ...
    def predict(self, x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(mean, std)`` for x of shape (m, d): both (m, p), latent std in target units."""
    def predict_mean(self, x: ArrayLike) -> NDArray[np.float64]:
        """Mean, shape (m, p)."""
    def predict_cov(self, x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(mean, cov)``: mean (m, p), cov (p, m, m)."""
    def log_marginal_likelihood(self) -> float: ...
    def log_marginal_likelihood_gradient(self) -> tuple[float, NDArray[np.float64]]:
        """``(value, d value / d theta)``, gradient shape (m + 2,)."""
    @property
    def n_samples(self) -> int: ...
    @property
    def input_dim(self) -> int: ...
    @property
    def outputs(self) -> int: ...
    @property
    def hyperparameters(self) -> Hyperparameters: ...
    @property
    def jitter(self) -> float: ...
    @property
    def observation_noise(self) -> NDArray[np.float64]:
        """Shape (p,), target units^2."""
    @property
    def output_offset(self) -> NDArray[np.float64]:
        """Shape (p,)."""
    @property
    def output_scale(self) -> NDArray[np.float64]:
        """Shape (p,)."""
    @property
    def cholesky_factor(self) -> NDArray[np.float64]:
        """Shape (n, n)."""
    @property
    def alpha(self) -> NDArray[np.float64]:
        """Shape (n, p)."""
    def __repr__(self) -> str: ...

@final
class OnlineGaussianProcess:
    """A GP over a sliding window of at most ``capacity`` samples, updated in O(n^2)."""

    def __new__(
        cls,
        hyperparameters: Hyperparameters,
        input_dim: int,
        outputs: int,
        capacity: int,
        *,
        standardise: bool = False,
    ) -> OnlineGaussianProcess: ...
    def push(self, x: ArrayLike, y: ArrayLike) -> int:
        """Append x (d,), y (p,); returns the sample's handle."""
    def pop_oldest(self) -> int: ...
    def replace_target(self, id: int, y: ArrayLike) -> None: ...
    def predict_one(self, x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(mean, variance)`` at x (d,): both (p,)."""
    def set_hyperparameters(self, hyperparameters: Hyperparameters) -> None: ...
    def refit_hyperparameters(
        self,
        *,
        restarts: int = 2,
        seed: int = 0,
        max_iterations: int = 200,
        gradient_tolerance: float = 1e-5,
        relative_tolerance: float = 1e-10,
        signal_variance_bounds: tuple[float, float] = (1e-5, 1e5),
        length_scale_bounds: tuple[float, float] = (1e-5, 1e5),
        noise_variance_bounds: tuple[float, float] = (1e-8, 1e5),
    ) -> OptimiseReport: ...
    def to_fitted(self) -> GaussianProcess: ...
    def log_marginal_likelihood(self) -> float: ...
    @property
    def ids(self) -> list[int]:
        """Handles in the window, oldest first."""
    @property
    def capacity(self) -> int: ...
    @property
    def input_dim(self) -> int: ...
    @property
    def outputs(self) -> int: ...
    @property
    def hyperparameters(self) -> Hyperparameters: ...
    @property
    def jitter(self) -> float: ...
    @property
    def inputs(self) -> NDArray[np.float64]:
        """Shape (len, d)."""
    @property
    def targets(self) -> NDArray[np.float64]:
        """Shape (len, p)."""
    def __len__(self) -> int: ...
    def __repr__(self) -> str: ...

# ---- tactile-sfv --------------------------------------------------------------------

PAPER_THRESHOLD: float
"""The paper's selection rule: keep channels with phi >= 0.1 on a [0, 1] score scale."""

class _PlayerValues(Protocol):
    @property
    def players(self) -> list[str]: ...
    @property
    def values(self) -> NDArray[np.float64]: ...

@final
class SubsetScores:
    """v(S) for every coalition of M players: ``scores[mask]``, shape (2**M,)."""

    def __new__(cls, players: Sequence[str], scores: ArrayLike) -> SubsetScores: ...
    @property
    def players(self) -> list[str]: ...
    @property
    def player_count(self) -> int: ...
    @property
    def scores(self) -> NDArray[np.float64]:
        """Shape (2**M,)."""
    def score(self, mask: int) -> float | None: ...
    def shapley(self) -> ShapleyValues: ...
    def banzhaf(self) -> BanzhafValues: ...
    def interaction(self, i: int, j: int) -> float: ...
    def interaction_matrix(self) -> NDArray[np.float64]:
        """Shape (M, M), Shapley values on the diagonal."""
    def __len__(self) -> int: ...
    def __repr__(self) -> str: ...

@final
class ShapleyValues:
    @property
    def players(self) -> list[str]: ...
    @property
    def values(self) -> NDArray[np.float64]:
        """Shape (M,)."""
    @property
    def efficiency_residual(self) -> float: ...
    def __repr__(self) -> str: ...

@final
class BanzhafValues:
    @property
    def players(self) -> list[str]: ...
    @property
    def values(self) -> NDArray[np.float64]:
        """Shape (M,)."""
    def __repr__(self) -> str: ...

@final
class SampledShapley:
    @property
    def players(self) -> list[str]: ...
    @property
    def values(self) -> NDArray[np.float64]:
        """Shape (M,)."""
    @property
    def standard_errors(self) -> NDArray[np.float64]:
        """Shape (M,)."""
    @property
    def permutations(self) -> int: ...
    @property
    def evaluations(self) -> int: ...
    def __repr__(self) -> str: ...

@final
class Selection:
    """Players chosen by value, rank order (value descending, then index ascending)."""

    @staticmethod
    def threshold(values: _PlayerValues, threshold: float = 0.1) -> Selection: ...
    @staticmethod
    def top_k(values: _PlayerValues, k: int) -> Selection: ...
    @staticmethod
    def cumulative_share(values: _PlayerValues, share: float) -> Selection: ...
    @property
    def indices(self) -> list[int]: ...
    @property
    def names(self) -> list[str]: ...
    @property
    def values(self) -> NDArray[np.float64]: ...
    @property
    def mask(self) -> int: ...
    def __len__(self) -> int: ...
    def __repr__(self) -> str: ...

def evaluate_all(players: Sequence[str], oracle: Callable[[int], float], *, parallel: bool = False) -> SubsetScores:
    """Score each of the 2**M coalitions once with ``oracle(mask)``."""

def sample_permutations(
    players: Sequence[str],
    oracle: Callable[[int], float],
    permutations: int,
    seed: int,
    *,
    antithetic: bool = False,
    parallel: bool = False,
) -> SampledShapley:
    """Monte Carlo Shapley values from seeded random permutations."""

# ---- tactile-signal: schema and traces ----------------------------------------------

@final
class Channel:
    """One column: name, kind (position/velocity/force), axis, unit, |value| limit."""

    def __new__(cls, name: str, kind: str, axis: str, unit: str, limit: float) -> Channel: ...
    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> str: ...
    @property
    def axis(self) -> str: ...
    @property
    def unit(self) -> str: ...
    @property
    def limit(self) -> float: ...
    def __repr__(self) -> str: ...
    def __eq__(self, other: object) -> bool: ...

@final
class Schema:
    """The channels of one side (``"operator"`` or ``"robot"``)."""

    def __new__(cls, side: str, channels: Sequence[Channel]) -> Schema: ...
    @staticmethod
    def paper_default(side: str) -> Schema: ...
    @staticmethod
    def one_dof(side: str) -> Schema: ...
    @staticmethod
    def six_dof(side: str) -> Schema: ...
    @staticmethod
    def from_toml(text: str) -> Schema: ...
    @staticmethod
    def from_toml_path(path: str | os.PathLike[str]) -> Schema: ...
    def to_toml(self) -> str: ...
    @property
    def side(self) -> str: ...
    @property
    def channels(self) -> list[Channel]: ...
    @property
    def names(self) -> list[str]: ...
    @property
    def qualified_names(self) -> list[str]: ...
    def index_of(self, name: str) -> int | None: ...
    def index_of_qualified(self, qualified: str) -> int: ...
    def __len__(self) -> int: ...
    def __repr__(self) -> str: ...
    def __eq__(self, other: object) -> bool: ...

@final
class Trace:
    """Uniformly sampled samples of one side: data shape (n, channels)."""

    def __new__(cls, schema: Schema, data: ArrayLike, rate_hz: float = 1000.0, t0_ns: int = 0) -> Trace: ...
    @property
    def schema(self) -> Schema: ...
    @property
    def side(self) -> str: ...
    @property
    def rate_hz(self) -> float: ...
    @property
    def t0_ns(self) -> int: ...
    @property
    def channels(self) -> int: ...
    @property
    def duration_s(self) -> float: ...
    @property
    def data(self) -> NDArray[np.float64]:
        """Shape (n, channels)."""
    def times_ns(self) -> NDArray[np.int64]:
        """Shape (n,)."""
    def column(self, name: str) -> NDArray[np.float64]:
        """Shape (n,)."""
    def slice(self, start: int, stop: int) -> Trace: ...
    def view(self, schema: Schema) -> Trace: ...
    def __len__(self) -> int: ...
    def __repr__(self) -> str: ...

@final
class TracePair:
    """Operator and robot traces of one recording, same rate and length."""

    def __new__(cls, operator: Trace, robot: Trace) -> TracePair: ...
    @property
    def operator(self) -> Trace: ...
    @property
    def robot(self) -> Trace: ...
    def __len__(self) -> int: ...
    def __repr__(self) -> str: ...

# ---- tactile-sim: simulator ---------------------------------------------------------

def tasks() -> list[str]:
    """The seven tasks' kebab-case names, in the paper's order."""

@final
class SimConfig:
    """Simulator parameters; ``SimConfig()`` is the default."""

    def __new__(cls) -> SimConfig: ...
    @staticmethod
    def from_toml(text: str) -> SimConfig: ...
    @staticmethod
    def from_toml_path(path: str | os.PathLike[str]) -> SimConfig: ...
    def to_toml(self) -> str: ...
    @property
    def rate_hz(self) -> float: ...
    @property
    def delay_ms(self) -> float: ...
    def __repr__(self) -> str: ...

@final
class Simulation:
    """Both sides of a simulated task plus the hidden ground truth."""

    @property
    def task(self) -> str: ...
    @property
    def title(self) -> str: ...
    @property
    def seed(self) -> int: ...
    @property
    def pair(self) -> TracePair: ...
    @property
    def operator(self) -> Trace: ...
    @property
    def robot(self) -> Trace: ...
    @property
    def delay_samples(self) -> int: ...
    @property
    def intent(self) -> NDArray[np.float64]:
        """Shape (n, 3), m."""
    @property
    def contact_force(self) -> NDArray[np.float64]:
        """Shape (n, 3), N."""
    @property
    def touch_floor(self) -> NDArray[np.bool_]: ...
    @property
    def touch_wall(self) -> NDArray[np.bool_]: ...
    def __len__(self) -> int: ...
    def __repr__(self) -> str: ...

def simulate(task: str, seconds: float, seed: int = 0, config: SimConfig | None = None) -> Simulation:
    """Simulate ``seconds`` of ``task`` at the configured rate, deterministic by seed."""

# ---- tactile-sim: network impairments -----------------------------------------------

@final
class Impairment:
    """Loss, delay + jitter, reordering and duplication of one link direction."""

    @staticmethod
    def ideal() -> Impairment: ...
    @staticmethod
    def from_toml(text: str) -> Impairment: ...
    @staticmethod
    def from_toml_path(path: str | os.PathLike[str]) -> Impairment: ...
    @staticmethod
    def from_json(text: str) -> Impairment: ...
    def to_json(self) -> str: ...
    @property
    def loss_rate(self) -> float: ...
    @property
    def mean_loss_burst_length(self) -> float | None: ...
    def schedule(self, n: int, period_ns: int = 1_000_000, seed: int = 0) -> Schedule: ...
    def __repr__(self) -> str: ...

@final
class Schedule:
    """When (if ever) each of n samples sent every ``period_ns`` arrives."""

    @property
    def period_ns(self) -> int: ...
    def delays_ns(self) -> NDArray[np.int64]:
        """Shape (n,); -1 = lost."""
    def arrivals_ns(self) -> NDArray[np.int64]:
        """Shape (n,); -1 = lost."""
    def lost(self) -> NDArray[np.bool_]: ...
    def duplicated(self) -> NDArray[np.bool_]: ...
    def classify(self, budget_ns: int) -> NDArray[np.int8]:
        """0 on time, 1 late, 2 lost; shape (n,)."""
    def counts(self, budget_ns: int) -> dict[str, int]: ...
    def deliveries(self) -> tuple[NDArray[np.uint64], NDArray[np.uint64], NDArray[np.bool_]]: ...
    def reordered_fraction(self) -> float: ...
    def __len__(self) -> int: ...
    def __repr__(self) -> str: ...

# ---- tactile-signal: importers and exporters ----------------------------------------

_Path = str | os.PathLike[str]

def read_iotactilesim(path: _Path) -> Trace:
    """The IoTactileSim ``sDB.txt`` log as an operator trace (paper schema)."""

def read_delimited(
    path: _Path,
    schema: Schema,
    *,
    delimiter: str | None = None,
    rate_hz: float = 1000.0,
    t0_ns: int = 0,
    time_column: str | None = None,
    time_unit: str = "ms",
) -> Trace:
    """A CSV/TSV with a header naming the schema's channels."""

class _TimeSteps(TypedDict):
    source_rows: int
    period_ns: float
    min_step_ns: float
    max_step_ns: float
    median_step_ns: float
    irregular_steps: int
    gap_steps: int
    max_gap_periods: float
    resampled: bool
    methods: list[Literal["linear", "hold"]] | None

class _DelimitedRead(TypedDict):
    trace: Trace
    gaps: list[int]
    steps: _TimeSteps | None

def read_delimited_with_gaps(
    path: _Path,
    schema: Schema,
    *,
    delimiter: str | None = None,
    rate_hz: float | None = None,
    t0_ns: int = 0,
    time_column: str | None = None,
    time_unit: str = "ms",
    resample: Literal["linear", "hold"] | None = None,
    max_gap_periods: float | None = None,
) -> _DelimitedRead:
    """``read_delimited`` resampling irregular time stamps onto the nominal grid, with the gaps."""

def write_delimited(trace: Trace, path: _Path, delimiter: str = "comma") -> None: ...
def read_npy(path: _Path, schema: Schema, rate_hz: float = 1000.0, t0_ns: int = 0) -> Trace:
    """A ``.npy`` array of shape (n, len(schema))."""

def write_npy(trace: Trace, path: _Path) -> None: ...
def read_client_server(
    client: _Path,
    server: _Path,
    *,
    alignment: str | float | None = None,
    rate_hz: float = 1000.0,
    max_gap_us: float | None = 100000.0,
) -> TracePair:
    """The paper's Client/Server CSV pair, aligned and resampled onto one grid."""

def write_paper_csv(
    trace: Trace, path: _Path, clock_offset_us: int = 0, jitter_sd_us: float = 0.0, seed: int = 0
) -> None: ...
def write_client_server(
    pair: TracePair,
    client: _Path,
    server: _Path,
    *,
    server_clock_offset_us: int = 0,
    jitter_sd_us: float = 0.0,
    seed: int = 0,
) -> None: ...

# ---- tactile-signal: MCAP recordings ------------------------------------------------

@final
class Recording:
    """A gatewayd MCAP recording: four sample topics, ``/events`` and ``/stats``."""

    @property
    def complete(self) -> bool: ...
    @staticmethod
    def sample_topics() -> list[str]: ...
    @property
    def other_topics(self) -> dict[str, int]: ...
    @property
    def channel_names(self) -> dict[str, list[str]]: ...
    def count(self, topic: str) -> int: ...
    def samples(self, topic: str) -> dict[str, NDArray[np.generic]]:
        """Columns of the topic's k samples; ``values``/``variance`` shape (k, c)."""
    def trace(self, topic: str, schema: Schema, rate_hz: float = 1000.0) -> Trace: ...
    def received_trace(self, topic: str, schema: Schema, rate_hz: float | None = None) -> dict[str, object]:
        """``{"trace", "gaps", "missing", "duplicates", "rejected"}`` of an ``/…/in`` topic."""
    @property
    def events(self) -> list[dict[str, object]]: ...
    @property
    def stats(self) -> list[dict[str, object]]: ...
    def __repr__(self) -> str: ...

def read_recording(path: _Path) -> Recording: ...
def detect_format(path: _Path) -> str:
    """``"iotactilesim"``, ``"paper-csv"``, ``"delimited"``, ``"npy"``, ``"npz"`` or ``"mcap"``."""

# ---- tactile-signal: windows, split, normalisation, metrics -------------------------

_Range = tuple[int, int]
_Windows = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.uintp]]

def chronological_split(rows: int, train: float = 0.7, validation: float = 0.15) -> tuple[_Range, _Range, _Range]:
    """``(train, validation, test)`` row ranges ``(start, stop)``."""

@final
class Normalisation:
    """Per-channel ``(x - mean) / std`` fitted on training rows."""

    def __new__(cls, mean: ArrayLike, std: ArrayLike) -> Normalisation: ...
    @staticmethod
    def fit(trace: Trace, start: int, stop: int) -> Normalisation: ...
    @property
    def mean(self) -> NDArray[np.float64]: ...
    @property
    def std(self) -> NDArray[np.float64]: ...
    def __repr__(self) -> str: ...

def windows(
    trace: Trace,
    start: int,
    stop: int,
    history: int,
    horizon: int,
    *,
    inputs: Sequence[int] | None = None,
    stride: int = 1,
    normalisation: Normalisation | None = None,
) -> _Windows:
    """``(inputs (k, history, len(inputs)), targets (k, horizon, channels), target_rows (k,))``."""

def windows_between_gaps(
    trace: Trace,
    start: int,
    stop: int,
    history: int,
    horizon: int,
    gaps: Sequence[int],
    *,
    inputs: Sequence[int] | None = None,
    stride: int = 1,
    normalisation: Normalisation | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.uintp], int]:
    """``windows`` with none spanning a gap, and the number dropped for gaps."""

def supervised(
    trace: Trace,
    history: int,
    horizon: int,
    *,
    inputs: Sequence[int] | None = None,
    stride: int = 1,
    train: float = 0.7,
    validation: float = 0.15,
) -> dict[str, object]:
    """Split, training normalisation and normalised windows of each split."""

@final
class ChannelStats:
    """Training-split mean, std, P1 and P99 per channel."""

    def __new__(cls, mean: ArrayLike, std: ArrayLike, p1: ArrayLike, p99: ArrayLike) -> ChannelStats: ...
    @staticmethod
    def from_trace(trace: Trace, start: int, stop: int) -> ChannelStats: ...
    @staticmethod
    def from_values(values: ArrayLike) -> ChannelStats: ...
    @property
    def mean(self) -> NDArray[np.float64]: ...
    @property
    def std(self) -> NDArray[np.float64]: ...
    @property
    def p1(self) -> NDArray[np.float64]: ...
    @property
    def p99(self) -> NDArray[np.float64]: ...
    @property
    def range_tolerance(self) -> NDArray[np.float64]: ...
    def __len__(self) -> int: ...
    def __repr__(self) -> str: ...

def score_forecasts(
    truth: ArrayLike, mean: ArrayLike, stats: ChannelStats, variance: ArrayLike | None = None
) -> dict[str, object]:
    """Metrics of n forecasts, arrays of shape (n, steps, channels)."""
