//! Bindings of the trace importers and exporters of `tactile-signal`, and of
//! `tactile-sim`'s jittered paper-CSV writer.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tactile_signal::{
    ClientServerOptions, ClockAlignment, DelimitedOptions, Delimiter, Resample, ResampleOptions,
    TimeUnit,
};
use tactile_sim::PaperCsvOptions;

use crate::errors;
use crate::signal::{PySchema, PyTrace, PyTracePair};

fn delimiter(name: &str) -> PyResult<Delimiter> {
    match name {
        "comma" | "," => Ok(Delimiter::Comma),
        "tab" | "\t" => Ok(Delimiter::Tab),
        "semicolon" | ";" => Ok(Delimiter::Semicolon),
        "whitespace" | " " => Ok(Delimiter::Whitespace),
        _ => Err(PyValueError::new_err(format!(
            "unknown delimiter {name:?}: expected \"comma\", \"tab\", \"semicolon\" or \"whitespace\""
        ))),
    }
}

fn time_unit(name: &str) -> PyResult<TimeUnit> {
    match name {
        "s" => Ok(TimeUnit::Seconds),
        "ms" => Ok(TimeUnit::Milliseconds),
        "us" => Ok(TimeUnit::Microseconds),
        "ns" => Ok(TimeUnit::Nanoseconds),
        _ => Err(PyValueError::new_err(format!(
            "unknown time unit {name:?}: expected \"s\", \"ms\", \"us\" or \"ns\""
        ))),
    }
}

/// Reads the IoTactileSim haptic log (``sDB.txt``: tab-separated, ``time SF_* MV_* MP_*``,
/// integer ms) as an operator trace in the paper's 9-channel schema
/// (``MP -> p``, ``MV -> v``, ``SF -> f``). ``FormatError`` names the file, line and column
/// of anything malformed.
#[pyfunction]
pub(crate) fn read_iotactilesim(py: Python<'_>, path: PathBuf) -> PyResult<PyTrace> {
    let inner = py
        .detach(|| tactile_signal::read_iotactilesim(&path))
        .map_err(errors::format)?;
    Ok(PyTrace { inner })
}

/// Reads a delimited text file with a header row, taking each channel of ``schema``
/// from the column named like it (``p_x`` or ``operator.p_x``, case-insensitive).
///
/// ``delimiter``: ``"comma"``, ``"tab"``, ``"semicolon"``, ``"whitespace"`` or ``None``
/// (detected from the header). Without ``time_column`` the rows are taken at
/// ``rate_hz`` from ``t0_ns``; with it (unit ``time_unit``: ``"s"``, ``"ms"``, ``"us"``,
/// ``"ns"``) the uniform time stamps define both.
#[pyfunction]
#[pyo3(signature = (path, schema, *, delimiter = None, rate_hz = 1000.0, t0_ns = 0, time_column = None, time_unit = "ms"))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn read_delimited(
    py: Python<'_>,
    path: PathBuf,
    schema: &PySchema,
    delimiter: Option<&str>,
    rate_hz: f64,
    t0_ns: i64,
    time_column: Option<String>,
    time_unit: &str,
) -> PyResult<PyTrace> {
    let options = DelimitedOptions {
        delimiter: delimiter.map(self::delimiter).transpose()?,
        rate_hz,
        t0_ns,
        time_column: time_column
            .map(|c| Ok::<_, PyErr>((c, self::time_unit(time_unit)?)))
            .transpose()?,
        resample: None,
    };
    let schema = &schema.inner;
    let inner = py
        .detach(|| tactile_signal::read_delimited(&path, schema, &options))
        .map_err(errors::format)?;
    Ok(PyTrace { inner })
}

/// ``read_delimited`` that resamples irregular time stamps onto the nominal grid
/// instead of refusing them, and returns the gaps: ``{"trace", "gaps", "steps"}``.
///
/// ``resample``: ``"linear"`` or ``"hold"`` for every channel, ``None`` for each
/// channel's kind's default (position and velocity linear, force hold). A step longer
/// than ``max_gap_periods`` nominal periods (default 5, must be > 1) is a gap: no grid point inside it, and the
/// first one after it is listed in ``gaps`` (rows whose predecessor is not the previous
/// sample). ``rate_hz``: without ``time_column`` the rate of the rows (default 1000);
/// with it the nominal rate of the grid (default: the median step). ``steps`` (``None``
/// without a time column): ``source_rows``, ``period_ns``, ``min_step_ns``,
/// ``max_step_ns``, ``median_step_ns``, ``irregular_steps`` (more than 1 % off the
/// period), ``gap_steps``, ``max_gap_periods``, ``resampled`` and ``methods`` (per
/// channel in column order; ``None`` when the stamps were uniform and taken as they are).
#[pyfunction]
#[pyo3(signature = (path, schema, *, delimiter = None, rate_hz = None, t0_ns = 0, time_column = None, time_unit = "ms", resample = None, max_gap_periods = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn read_delimited_with_gaps<'py>(
    py: Python<'py>,
    path: PathBuf,
    schema: &PySchema,
    delimiter: Option<&str>,
    rate_hz: Option<f64>,
    t0_ns: i64,
    time_column: Option<String>,
    time_unit: &str,
    resample: Option<&str>,
    max_gap_periods: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let method = resample
        .map(str::parse::<Resample>)
        .transpose()
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let options = DelimitedOptions {
        delimiter: delimiter.map(self::delimiter).transpose()?,
        rate_hz: rate_hz.unwrap_or(DelimitedOptions::default().rate_hz),
        t0_ns,
        time_column: time_column
            .map(|c| Ok::<_, PyErr>((c, self::time_unit(time_unit)?)))
            .transpose()?,
        resample: Some(ResampleOptions {
            method,
            max_gap_periods: max_gap_periods.unwrap_or(ResampleOptions::default().max_gap_periods),
            rate_hz,
        }),
    };
    let schema = &schema.inner;
    let read = py
        .detach(|| tactile_signal::read_delimited_with_gaps(&path, schema, &options))
        .map_err(errors::format)?;
    let d = PyDict::new(py);
    d.set_item("trace", PyTrace { inner: read.trace })?;
    d.set_item("gaps", read.gaps)?;
    let steps = match read.steps {
        None => None,
        Some(r) => {
            let s = PyDict::new(py);
            s.set_item("source_rows", r.source_rows)?;
            s.set_item("period_ns", r.period_ns)?;
            s.set_item("min_step_ns", r.min_step_ns)?;
            s.set_item("max_step_ns", r.max_step_ns)?;
            s.set_item("median_step_ns", r.median_step_ns)?;
            s.set_item("irregular_steps", r.irregular_steps)?;
            s.set_item("gap_steps", r.gap_steps)?;
            s.set_item("max_gap_periods", r.max_gap_periods)?;
            s.set_item("resampled", r.methods.is_some())?;
            let methods: Option<Vec<&str>> = r
                .methods
                .map(|m| m.into_iter().map(Resample::name).collect());
            s.set_item("methods", methods)?;
            Some(s)
        }
    };
    d.set_item("steps", steps)?;
    Ok(d)
}

/// Writes ``trace`` as delimited text: header ``time_ns`` then the channel names
/// (``read_delimited(..., time_column="time_ns", time_unit="ns")`` restores it exactly).
#[pyfunction]
#[pyo3(signature = (trace, path, delimiter = "comma"))]
pub(crate) fn write_delimited(
    py: Python<'_>,
    trace: &PyTrace,
    path: PathBuf,
    delimiter: &str,
) -> PyResult<()> {
    let d = self::delimiter(delimiter)?;
    let t = &trace.inner;
    py.detach(|| tactile_signal::write_delimited(t, &path, d))
        .map_err(errors::format)
}

/// Reads a NumPy ``.npy`` array of shape (n, len(schema)) (or (n,) for one channel),
/// float64 or float32, as a trace at ``rate_hz`` from ``t0_ns``.
#[pyfunction]
#[pyo3(signature = (path, schema, rate_hz = 1000.0, t0_ns = 0))]
pub(crate) fn read_npy(
    py: Python<'_>,
    path: PathBuf,
    schema: &PySchema,
    rate_hz: f64,
    t0_ns: i64,
) -> PyResult<PyTrace> {
    let schema = &schema.inner;
    let inner = py
        .detach(|| tactile_signal::read_npy(&path, schema, rate_hz, t0_ns))
        .map_err(errors::format)?;
    Ok(PyTrace { inner })
}

/// Writes the trace's data as a C-order float64 ``.npy`` of shape (n, channels).
#[pyfunction]
pub(crate) fn write_npy(py: Python<'_>, trace: &PyTrace, path: PathBuf) -> PyResult<()> {
    let t = &trace.inner;
    py.detach(|| tactile_signal::write_npy(t, &path))
        .map_err(errors::format)
}

/// Reads the paper's Client (operator) / Server (robot) CSV pair and resamples the
/// overlap of the two onto a uniform ``rate_hz`` grid (client clock).
///
/// ``alignment``: ``"shared-clock"`` (both stamped on one time base), ``"first-sample"``
/// (both began at the same instant) or a number: the server clock minus the client
/// clock, in µs. ``max_gap_us``: longest tolerated gap between time stamps of one file
/// (``None`` disables the check).
#[pyfunction]
#[pyo3(signature = (client, server, *, alignment = None, rate_hz = 1000.0, max_gap_us = Some(100_000.0)))]
pub(crate) fn read_client_server(
    py: Python<'_>,
    client: PathBuf,
    server: PathBuf,
    alignment: Option<&Bound<'_, PyAny>>,
    rate_hz: f64,
    max_gap_us: Option<f64>,
) -> PyResult<PyTracePair> {
    let alignment = match alignment {
        None => ClockAlignment::SharedClock,
        Some(a) => {
            if let Ok(offset) = a.extract::<f64>() {
                ClockAlignment::ServerOffsetUs(offset)
            } else {
                match a.extract::<String>()?.as_str() {
                    "shared-clock" => ClockAlignment::SharedClock,
                    "first-sample" => ClockAlignment::FirstSample,
                    other => {
                        return Err(PyValueError::new_err(format!(
                            "unknown alignment {other:?}: expected \"shared-clock\", \"first-sample\" or a server-minus-client offset in µs"
                        )));
                    }
                }
            }
        }
    };
    let options = ClientServerOptions {
        alignment,
        rate_hz,
        max_gap_us,
    };
    let inner = py
        .detach(|| tactile_signal::read_client_server(&client, &server, &options))
        .map_err(errors::format)?;
    Ok(PyTracePair { inner })
}

/// Writes one side in the paper's CSV layout (``Timestamp,Px,...,Fz,PacketRate``), time
/// stamps in integer µs shifted by ``clock_offset_us`` plus Gaussian jitter of standard
/// deviation ``jitter_sd_us`` (seeded). The trace must use the paper's 9-channel schema.
#[pyfunction]
#[pyo3(signature = (trace, path, clock_offset_us = 0, jitter_sd_us = 0.0, seed = 0))]
pub(crate) fn write_paper_csv(
    py: Python<'_>,
    trace: &PyTrace,
    path: PathBuf,
    clock_offset_us: i64,
    jitter_sd_us: f64,
    seed: u64,
) -> PyResult<()> {
    let t = &trace.inner;
    py.detach(|| {
        tactile_sim::write_jittered_paper_csv(t, &path, clock_offset_us, jitter_sd_us, seed)
    })
    .map_err(errors::sim)
}

/// Writes a pair as the paper's Client (operator) and Server (robot) files; the
/// server's stamps are shifted by ``server_clock_offset_us``.
#[pyfunction]
#[pyo3(signature = (pair, client, server, *, server_clock_offset_us = 0, jitter_sd_us = 0.0, seed = 0))]
pub(crate) fn write_client_server(
    py: Python<'_>,
    pair: &PyTracePair,
    client: PathBuf,
    server: PathBuf,
    server_clock_offset_us: i64,
    jitter_sd_us: f64,
    seed: u64,
) -> PyResult<()> {
    let options = PaperCsvOptions {
        server_clock_offset_us,
        jitter_sd_us,
        seed,
    };
    let p = &pair.inner;
    py.detach(|| tactile_sim::write_jittered_client_server(p, &client, &server, &options))
        .map_err(errors::sim)
}

/// The format of the trace file at ``path``, detected from its first bytes:
/// ``"iotactilesim"``, ``"paper-csv"``, ``"delimited"``, ``"npy"``, ``"npz"`` or ``"mcap"``.
#[pyfunction]
pub(crate) fn detect_format(path: PathBuf) -> PyResult<&'static str> {
    tactile_signal::detect_format(&path)
        .map(tactile_signal::TraceFormat::name)
        .map_err(errors::format)
}
