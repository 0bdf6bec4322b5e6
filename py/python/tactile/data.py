"""Recordings: one :class:`tactile._core.Trace` per side, read from any trace file.

The data model is the Rust core's: a :class:`Recording` is a name and a
``Trace`` (schema, rate, samples) per side, plus, for a gatewayd MCAP
recording, the rows where samples were lost (``gaps``). The chronological
split, the training normalisation, the windows and the metrics are the
signal crate's (``tactile._core``); this module only chooses which reader a
file needs and which schema its columns follow.

Where a file names its channels (a delimited header, the IoTactileSim log,
the paper CSV) the schema comes from it; where it does not (``.npy``, MCAP)
it is ``--schema`` or the one built-in schema with that many channels.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from tactile._core import (
    Schema,
    SimConfig,
    TactileError,
    Trace,
    chronological_split,
    detect_format,
    read_client_server,
    read_delimited_with_gaps,
    read_iotactilesim,
    read_npy,
    read_recording,
    tasks,
)
from tactile._core import simulate as _simulate

__all__ = [
    "read_json_record",
    "FORMATS",
    "RESAMPLE",
    "SCHEMAS",
    "SIDES",
    "TASKS",
    "Recording",
    "TraceFileError",
    "data_digest",
    "load_recording",
    "real_trace_path",
    "resolve_schema",
    "save_recording",
    "simulate",
    "split_rows",
    "view",
]

Side = Literal["operator", "robot"]
SIDES: tuple[Side, ...] = ("operator", "robot")
Resample = Literal["linear", "hold"]
RESAMPLE: tuple[Resample, ...] = ("linear", "hold")
TASKS: tuple[str, ...] = tuple(tasks())
FORMATS = ("iotactilesim", "paper-csv", "delimited", "npy", "npz", "mcap")
SCHEMAS = ("paper-default", "one-dof", "six-dof")
_BUILT_IN = {"paper-default": Schema.paper_default, "one-dof": Schema.one_dof, "six-dof": Schema.six_dof}
# Header names of a time column and the unit each implies.
_TIME_COLUMNS = {"time": "s", "t": "s", "time_s": "s", "time_ms": "ms", "time_us": "us",
                 "time_ns": "ns", "timestamp_ns": "ns", "stamp_ns": "ns"}


class TraceFileError(ValueError):
    """A trace file cannot be read as asked: names the file, the record and what was expected."""


@dataclass(frozen=True)
class Recording:
    """A named recording: the operator side and/or the robot side, each a ``Trace``.

    ``gaps[side]`` are the rows whose predecessor is not the previous sample
    (lost samples of a gatewayd recording); windows never span them.
    (lost samples of a gatewayd recording, holes in the time column of a
    resampled delimited file); windows never span them. ``lost`` counts, per
    side, the samples the reader left out (lost, duplicated or rejected), and
    ``steps``, per side of a delimited file with a time column, its time
    steps and whether and how they were resampled (the signal crate's
    report), for ``tactile inspect``.
    """

    name: str
    sides: dict[str, Trace]
    gaps: dict[str, list[int]] = field(default_factory=dict)
    lost: dict[str, dict[str, int]] = field(default_factory=dict)
    source: str = ""
    steps: dict[str, dict[str, object]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.sides:
            raise ValueError(f"recording {self.name!r} has no side")
        rates = {t.rate_hz for t in self.sides.values()}
        if len(rates) > 1:
            raise ValueError(f"recording {self.name!r}: the sides have different rates {sorted(rates)}")

    def __len__(self) -> int:
        return min(len(t) for t in self.sides.values())

    @property
    def rate_hz(self) -> float:
        return next(iter(self.sides.values())).rate_hz

    def side(self, side: str) -> Trace:
        """The trace of ``side``; a clear error when the recording lacks it."""
        if side not in self.sides:
            raise ValueError(f"recording {self.name!r} has no {side} side (has {', '.join(self.sides)})")
        return self.sides[side]

    def gaps_of(self, side: str) -> list[int]:
        return self.gaps.get(side, [])


def split_rows(rows: int) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int]]:
    """The protocol's 70 / 15 / 15 % chronological split (the signal crate's)."""
    return chronological_split(rows)


def real_trace_path() -> Path:
    """``<repo>/../shared/data/iotactilesim/sDB.txt`` (the real trace; never copied)."""
    return Path(__file__).resolve().parents[3].parent / "shared" / "data" / "iotactilesim" / "sDB.txt"


def resolve_schema(spec: str | Schema | None, side: str) -> Schema | None:
    """``paper-default``, ``one-dof``, ``six-dof`` or a schema TOML file, for ``side``."""
    if spec is None or isinstance(spec, Schema):
        return spec
    if spec in _BUILT_IN:
        return _BUILT_IN[spec](side)
    path = Path(spec)
    if not path.is_file():
        raise TraceFileError(f"--schema {spec!r}: expected one of {', '.join(SCHEMAS)} or a schema TOML file")
    try:
        schema = Schema.from_toml_path(path)
    except TactileError as e:
        raise TraceFileError(f"--schema {spec}: {e}") from e
    if schema.side != side:
        raise TraceFileError(f"--schema {spec}: the schema is for the {schema.side} side, not {side}")
    return schema


def _schema_by_count(channels: int, side: str, path: Path) -> Schema:
    fits = [name for name, make in _BUILT_IN.items() if len(make(side)) == channels]
    if len(fits) != 1:
        raise TraceFileError(f"{path}: {channels} channels and no --schema; give --schema "
                             f"({', '.join(SCHEMAS)} or a TOML file)")
    return _BUILT_IN[fits[0]](side)


def _recorded_schema(names: list[str], schema: Schema | None, side: str, path: Path) -> Schema | None:
    """The schema a recording names its channels by (gatewayd writes them into
    each sample topic's metadata): the built-in one with those names when none
    is given, a given one only if its names are the recorded ones. ``None``
    where the recording names none (older recordings)."""
    if not names:
        return None
    if schema is not None:
        if list(schema.names) != names:
            raise TraceFileError(f"{path}: the recording's {side} channels are [{', '.join(names)}], "
                                 f"the schema's [{', '.join(schema.names)}]")
        return schema
    for make in _BUILT_IN.values():
        if list(make(side).names) == names:
            return make(side)
    raise TraceFileError(f"{path}: no built-in schema has the recording's {side} channels "
                         f"[{', '.join(names)}]; give --schema (a TOML file)")


def _header(path: Path) -> list[str]:
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.strip():
                return [c.strip() for c in line.replace(";", ",").replace("\t", ",").split(",")]
    return []


def _delimited_schema(header: list[str], side: str, path: Path) -> Schema:
    """The built-in schema whose channels (bare or ``side.``-qualified) the header holds."""
    names = {h.lower() for h in header}
    for make in _BUILT_IN.values():
        schema = make(side)
        if all(n.lower() in names or q.lower() in names for n, q in zip(schema.names, schema.qualified_names)):
            return schema
    raise TraceFileError(f"{path}: line 1: the header {header} holds no built-in schema's channels "
                         f"for the {side} side; give --schema FILE.toml")


def _read_side(path: Path, fmt: str, side: str, schema: Schema | None, rate_hz: float | None,
               resample: Resample | None = None, max_gap_periods: float | None = None):
    """One side of ``path``: ``(trace, gaps, lost, steps)``."""
    if fmt == "iotactilesim":
        if side != "operator":
            raise TraceFileError(f"{path}: an IoTactileSim log holds the operator side only")
        return read_iotactilesim(path), [], {}, None
    if fmt == "delimited":
        header = _header(path)
        schema = schema or _delimited_schema(header, side, path)
        time = next((h for h in header if h.lower() in _TIME_COLUMNS), None)
        if time is None and rate_hz is None:
            raise TraceFileError(f"{path}: line 1: no time column ({', '.join(_TIME_COLUMNS)}) in the "
                                 f"header {header}; give --rate HZ")
        read = read_delimited_with_gaps(path, schema, rate_hz=rate_hz, time_column=time,
                                        time_unit=_TIME_COLUMNS[time.lower()] if time else "ms",
                                        resample=resample, max_gap_periods=max_gap_periods)
        steps = read["steps"]
        return read["trace"], read["gaps"], {}, dict(steps) if steps is not None else None
    if fmt == "npy":
        data = np.load(path, mmap_mode="r")
        schema = schema or _schema_by_count(data.shape[1] if data.ndim == 2 else 1, side, path)
        return read_npy(path, schema, rate_hz=rate_hz or 1000.0), [], {}, None
    if fmt == "mcap":
        rec = read_recording(path)
        topic = f"/{side}/in"
        if rec.count(topic) == 0:
            raise TraceFileError(f"{path}: topic {topic} has no samples")
        schema = _recorded_schema(rec.channel_names[side], schema, side, path) or schema
        if schema is None:
            width = rec.samples(topic)["values"].shape[1]
            schema = _schema_by_count(width, side, path)
        got = rec.received_trace(topic, schema, rate_hz)
        lost = {k: int(got[k]) for k in ("missing", "duplicates", "rejected")}  # type: ignore[call-overload]
        return got["trace"], list(got["gaps"]), lost, None  # type: ignore[call-overload]
    raise TraceFileError(f"{path}: format {fmt!r} has no single-file reader here")


def load_recording(path: str | Path, *, format: str | None = None, schema: str | Schema | None = None,
                   rate_hz: float | None = None, side: Side | None = None, resample: Resample | None = None,
                   max_gap_periods: float | None = None) -> Recording:
    """Read a trace file of any supported format (detected from its content unless ``format``).

    ``side`` picks one side of a two-sided file (MCAP, ``.npz``); by default
    every side the file has is read. ``rate_hz`` is the rate of a file
    without time stamps, and the nominal rate that irregular time stamps of a
    delimited file are resampled onto (default: their median step);
    ``resample`` (``linear``, ``hold``; default by channel kind) and
    ``max_gap_periods`` (default 5) say how. A Client/Server pair is given as
    ``CLIENT,SERVER``. Errors are :class:`TraceFileError` (a ``ValueError``)
    naming the file, the line or record, and what was expected.
    """
    text = str(path)
    try:
        if "," in text and not Path(text).exists():
            client, server = (Path(p) for p in text.split(",", 1))
            pair = read_client_server(client, server, rate_hz=rate_hz or 1000.0)
            sides = {"operator": pair.operator, "robot": pair.robot}
            return Recording(client.stem, {s: t for s, t in sides.items() if side in (None, s)}, source=text)
        p = Path(text)
        if not p.is_file():
            raise TraceFileError(f"{p}: no such file")
        fmt = format or detect_format(p)
        if fmt not in FORMATS:
            raise TraceFileError(f"--format {fmt!r}: expected one of {', '.join(FORMATS)}")
        if fmt == "paper-csv":
            raise TraceFileError(f"{p}: one file of a Client/Server pair; give --trace CLIENT.csv,SERVER.csv")
        if fmt == "npz":
            return _load_npz(p, schema, side)
        wanted: tuple[str, ...] = (side,) if side else (("operator", "robot") if fmt == "mcap" else ("operator",))
        if fmt == "delimited" and side is None:
            # A header of qualified names (`robot.p_x`) says which sides the file holds.
            named = tuple(s for s in SIDES if any(h.lower().startswith(f"{s}.") for h in _header(p)))
            wanted = named or wanted
        sides, gaps, lost, steps = {}, {}, {}, {}
        for s in wanted:
            if fmt == "mcap" and side is None and read_recording(p).count(f"/{s}/in") == 0:
                continue
            trace, g, dropped, timing = _read_side(p, fmt, s, resolve_schema(schema, s), rate_hz, resample,
                                                   max_gap_periods)
            sides[s], gaps[s], lost[s] = trace, g, dropped
            if timing is not None:
                steps[s] = timing
        return Recording(p.stem, sides, gaps, lost, source=fmt, steps=steps)
    except TactileError as e:
        raise TraceFileError(str(e)) from e
    except (OSError, ValueError) as e:
        if isinstance(e, TraceFileError):
            raise
        raise TraceFileError(f"{path}: {e}") from e


def _load_npz(path: Path, schema: str | Schema | None, side: Side | None) -> Recording:
    """Our own ``.npz`` (``tactile simulate``/``import``): per side an array, its schema TOML and the rate."""
    with np.load(path) as z:
        present = [s for s in SIDES if s in z.files and side in (None, s)]
        if not present:
            raise TraceFileError(f"{path}: holds no {side or 'operator or robot'} array (has {z.files})")
        rate = float(z["rate_hz"]) if "rate_hz" in z.files else 1000.0
        sides: dict[str, Trace] = {}
        for s in present:
            data = z[s]
            bad = np.argwhere(~np.isfinite(data))
            if len(bad):
                row, col = (int(v) for v in bad[0])
                raise TraceFileError(f"{path}: array {s!r} row {row} column {col}: {data[row, col]} is not "
                                     "a finite number")
            given = resolve_schema(schema, s)
            stored = Schema.from_toml(str(z[f"{s}_schema"])) if f"{s}_schema" in z.files else None
            if stored is not None:
                trace = Trace(stored, data, rate)
                sides[s] = trace if given is None or given == stored else view(trace, given)
            else:
                sides[s] = Trace(given or _schema_by_count(data.shape[1], s, path), data, rate)
    return Recording(path.stem, sides, source="npz")


def save_recording(rec: Recording, path: str | Path) -> None:
    """Write ``rec`` as an ``.npz``: per side its array and schema TOML, and the rate."""
    arrays: dict[str, np.ndarray] = {"rate_hz": np.array(rec.rate_hz)}
    for s, t in rec.sides.items():
        arrays[s] = t.data
        arrays[f"{s}_schema"] = np.array(t.schema.to_toml())
    np.savez_compressed(Path(path), **arrays)  # type: ignore[arg-type]


def data_digest(values: np.ndarray) -> str:
    """``sha256:<hex>`` of the float64 row-major bytes (the bundle's ``data_digest``)."""
    return "sha256:" + hashlib.sha256(np.ascontiguousarray(values, dtype="<f8").tobytes()).hexdigest()


def simulate(task: str, seconds: float = 20.0, seed: int = 0, schema: str | None = None,
             rate_hz: float | None = None) -> Recording:
    """Simulate one of the seven tasks (the Rust simulator), both sides.

    ``schema`` (``one-dof``, ``six-dof``, a TOML file) takes the view of each
    side that schema names: its channels must be among the simulator's
    (``one-dof`` is x position, velocity and force). ``rate_hz`` samples
    both sides at that rate instead of the simulator's default 1 kHz.
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {', '.join(TASKS)}")
    config = None if rate_hz is None else SimConfig.from_toml(f"rate-hz = {float(rate_hz)!r}")
    sim = _simulate(task, seconds, seed, config)
    sides = {"operator": sim.operator, "robot": sim.robot}
    if schema is not None:
        sides = {s: view(t, resolve_schema(schema, s)) for s, t in sides.items()}  # type: ignore[arg-type]
    return Recording(task, sides, source="simulator")


def view(trace: Trace, schema: Schema) -> Trace:
    """The columns of ``trace`` that ``schema`` names, as a trace of that schema (the Rust ``Trace.view``)."""
    try:
        return trace.view(schema)
    except TactileError as e:
        raise ValueError(str(e)) from e


def read_json_record(path: str | Path, fmt: str, what: str) -> dict:
    """A JSON record this package wrote, checked by its ``format`` field: a file that cannot be
    read or parsed, or has another format, is a ``ValueError`` naming the file and ``what`` it
    should have been."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: cannot read the {what} ({e})") from e
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        found = doc.get("format") if isinstance(doc, dict) else None
        raise ValueError(f"{path}: `format` is {found!r}, expected {fmt!r}")
    return doc
