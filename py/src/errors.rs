//! One Python exception class per Rust error kind, all deriving from
//! `tactile.TactileError`; the message is the Rust error's `Display` followed
//! by its `source()` chain (e.g. the TOML parser's line and column).
//!
//! The Rust error enums are foreign to this crate, so `From<_> for PyErr`
//! cannot be implemented here (orphan rule); each kind gets a conversion
//! function used as `.map_err(errors::gp)`.

use std::error::Error;

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    tactile,
    TactileError,
    PyException,
    "Base class of every error raised by tactile's Rust core."
);
create_exception!(
    tactile,
    GpError,
    TactileError,
    "A Gaussian-process fit, update or prediction failed (tactile-gp `GpError`)."
);
create_exception!(
    tactile,
    SfvError,
    TactileError,
    "A Shapley computation got invalid input or its scoring oracle failed (tactile-sfv `SfvError`)."
);
create_exception!(
    tactile,
    SchemaError,
    TactileError,
    "A channel schema is invalid or cannot be read (tactile-signal `SchemaError`)."
);
create_exception!(
    tactile,
    TraceError,
    TactileError,
    "A trace or trace pair cannot be built (tactile-signal `TraceError`)."
);
create_exception!(
    tactile,
    SimError,
    TactileError,
    "The simulator's configuration is invalid or its loop went unstable (tactile-sim `SimError`)."
);
create_exception!(
    tactile,
    ImpairmentError,
    TactileError,
    "A network-impairment configuration is invalid or cannot be read (tactile-sim `ImpairmentError`)."
);

create_exception!(
    tactile,
    FormatError,
    TraceError,
    "A trace file cannot be read or written (tactile-signal `FormatError`; names the file, the line, cell or array element, and what was expected)."
);
create_exception!(
    tactile,
    RecordingError,
    TactileError,
    "An MCAP recording cannot be read (tactile-signal `RecordingError`; names the file, topic and message)."
);

create_exception!(
    tactile,
    WindowError,
    TactileError,
    "Supervised windows, a split or a normalisation cannot be built (tactile-signal `WindowError`)."
);
create_exception!(
    tactile,
    MetricsError,
    TactileError,
    "Predictions cannot be scored (tactile-signal `MetricsError`)."
);

/// `Display` of `e` and of every error in its `source()` chain, joined by ": ".
fn message(e: &dyn Error) -> String {
    let mut out = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let text = s.to_string();
        if !out.ends_with(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        source = s.source();
    }
    out
}

/// `tactile_gp::GpError` as `tactile.GpError`.
pub(crate) fn gp(e: tactile_gp::GpError) -> PyErr {
    GpError::new_err(message(&e))
}

/// `tactile_sfv::SfvError` as `tactile.SfvError`.
pub(crate) fn sfv(e: tactile_sfv::SfvError) -> PyErr {
    SfvError::new_err(message(&e))
}

/// `tactile_signal::SchemaError` as `tactile.SchemaError`.
pub(crate) fn schema(e: tactile_signal::SchemaError) -> PyErr {
    SchemaError::new_err(message(&e))
}

/// `tactile_signal::TraceError` as `tactile.TraceError`, or `tactile.SchemaError`
/// when the trace failed because of its schema.
pub(crate) fn trace(e: tactile_signal::TraceError) -> PyErr {
    match e {
        tactile_signal::TraceError::Schema(e) => schema(e),
        e => TraceError::new_err(message(&e)),
    }
}

/// `tactile_sim::SimError` as `tactile.SimError`, or as its file's class when
/// writing the simulated output failed.
pub(crate) fn sim(e: tactile_sim::SimError) -> PyErr {
    match e {
        tactile_sim::SimError::Format(e) => format(e),
        e => SimError::new_err(message(&e)),
    }
}

/// `tactile_sim::ImpairmentError` as `tactile.ImpairmentError`.
pub(crate) fn impairment(e: tactile_sim::ImpairmentError) -> PyErr {
    ImpairmentError::new_err(message(&e))
}

/// `tactile_signal::FormatError` as `tactile.FormatError`, or as
/// `tactile.SchemaError` / `tactile.TraceError` when the schema or the trace
/// built from the file is what failed (the message still names the file).
pub(crate) fn format(e: tactile_signal::FormatError) -> PyErr {
    use tactile_signal::FormatErrorKind as K;
    let text = message(&e);
    match e.kind {
        K::Schema(_) => SchemaError::new_err(text),
        K::Trace(_) => TraceError::new_err(text),
        _ => FormatError::new_err(text),
    }
}

/// `tactile_signal::RecordingError` as `tactile.RecordingError`.
pub(crate) fn recording(e: tactile_signal::RecordingError) -> PyErr {
    RecordingError::new_err(message(&e))
}

/// `tactile_signal::WindowError` as `tactile.WindowError`.
pub(crate) fn window(e: tactile_signal::WindowError) -> PyErr {
    WindowError::new_err(message(&e))
}

/// `tactile_signal::MetricsError` as `tactile.MetricsError`.
pub(crate) fn metrics(e: tactile_signal::MetricsError) -> PyErr {
    MetricsError::new_err(message(&e))
}

/// Adds the exception classes to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("TactileError", py.get_type::<TactileError>())?;
    m.add("GpError", py.get_type::<GpError>())?;
    m.add("SfvError", py.get_type::<SfvError>())?;
    m.add("SchemaError", py.get_type::<SchemaError>())?;
    m.add("TraceError", py.get_type::<TraceError>())?;
    m.add("SimError", py.get_type::<SimError>())?;
    m.add("ImpairmentError", py.get_type::<ImpairmentError>())?;
    m.add("FormatError", py.get_type::<FormatError>())?;
    m.add("RecordingError", py.get_type::<RecordingError>())?;
    m.add("WindowError", py.get_type::<WindowError>())?;
    m.add("MetricsError", py.get_type::<MetricsError>())?;
    Ok(())
}
