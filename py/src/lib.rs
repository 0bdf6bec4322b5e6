//! `tactile._core`: the pyo3 extension module behind the `tactile` Python package.
//!
//! This crate only converts. NumPy arrays (always `float64`, C order) are
//! copied into the Rust crates' slices, the crates do the work with the GIL
//! released, and the results come back as fresh NumPy arrays. Every Rust error
//! kind maps onto one Python exception class deriving from
//! `tactile.TactileError`, carrying the Rust error's `Display` text (which names
//! the file, line, field or value at fault).
//!
//! The Python-facing API and its shapes are documented in
//! `python/tactile/_core.pyi`, which a test checks against this module.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod arrays;
mod errors;
mod formats;
mod gp;
mod impairment;
mod names;
mod recording;
mod sfv;
mod signal;
mod sim;
mod windows;

use pyo3::prelude::*;

/// The extension module `tactile._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_class::<gp::PyHyperparameters>()?;
    m.add_class::<gp::PyOptimiseReport>()?;
    m.add_class::<gp::PyGaussianProcess>()?;
    m.add_class::<gp::PyOnlineGp>()?;
    m.add("PAPER_THRESHOLD", tactile_sfv::PAPER_THRESHOLD)?;
    m.add_class::<sfv::PySubsetScores>()?;
    m.add_class::<sfv::PyShapleyValues>()?;
    m.add_class::<sfv::PyBanzhafValues>()?;
    m.add_class::<sfv::PySampledShapley>()?;
    m.add_class::<sfv::PySelection>()?;
    m.add_function(wrap_pyfunction!(sfv::evaluate_all, m)?)?;
    m.add_function(wrap_pyfunction!(sfv::sample_permutations, m)?)?;
    m.add_class::<signal::PyChannel>()?;
    m.add_class::<signal::PySchema>()?;
    m.add_class::<signal::PyTrace>()?;
    m.add_class::<signal::PyTracePair>()?;
    m.add_class::<sim::PySimConfig>()?;
    m.add_class::<sim::PySimulation>()?;
    m.add_class::<impairment::PyImpairment>()?;
    m.add_class::<impairment::PySchedule>()?;
    m.add_function(wrap_pyfunction!(sim::tasks, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(formats::read_iotactilesim, m)?)?;
    m.add_function(wrap_pyfunction!(formats::read_delimited, m)?)?;
    m.add_function(wrap_pyfunction!(formats::read_delimited_with_gaps, m)?)?;
    m.add_function(wrap_pyfunction!(formats::write_delimited, m)?)?;
    m.add_function(wrap_pyfunction!(formats::read_npy, m)?)?;
    m.add_function(wrap_pyfunction!(formats::write_npy, m)?)?;
    m.add_function(wrap_pyfunction!(formats::read_client_server, m)?)?;
    m.add_function(wrap_pyfunction!(formats::write_paper_csv, m)?)?;
    m.add_function(wrap_pyfunction!(formats::write_client_server, m)?)?;
    m.add_function(wrap_pyfunction!(formats::detect_format, m)?)?;
    m.add_class::<recording::PyRecording>()?;
    m.add_function(wrap_pyfunction!(recording::read_recording, m)?)?;
    m.add_function(wrap_pyfunction!(windows::chronological_split, m)?)?;
    m.add_class::<windows::PyNormalisation>()?;
    m.add_function(wrap_pyfunction!(windows::windows, m)?)?;
    m.add_function(wrap_pyfunction!(windows::windows_between_gaps, m)?)?;
    m.add_function(wrap_pyfunction!(windows::supervised, m)?)?;
    m.add_class::<windows::PyChannelStats>()?;
    m.add_function(wrap_pyfunction!(windows::score_forecasts, m)?)?;
    Ok(())
}
