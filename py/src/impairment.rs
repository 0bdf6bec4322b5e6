//! Bindings of `tactile-sim`'s network impairments: the validated model and
//! the schedule of a stream's fates.

use std::path::PathBuf;

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use tactile_sim::{Impairment, ImpairmentConfig, Schedule, Timeliness};

use crate::errors;

/// A validated network impairment of one link direction: loss (none, Bernoulli,
/// Gilbert-Elliott), delay (constant + normal or Pareto jitter), reordering and
/// duplication.
///
/// Build with ``Impairment.ideal()``, ``from_toml``, ``from_toml_path`` or ``from_json``
/// (the kebab-case layout of the crate's ``ImpairmentConfig``, e.g.
/// ``{"loss": {"model": "bernoulli", "probability": 0.01}, "delay": {"base-ms": 2,
/// "jitter": {"model": "normal", "std-ms": 0.5}}}``).
#[pyclass(module = "tactile._core", name = "Impairment", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyImpairment {
    inner: Impairment,
}

impl PyImpairment {
    fn from_config(config: ImpairmentConfig) -> PyResult<Self> {
        Ok(Self {
            inner: config.validate().map_err(errors::impairment)?,
        })
    }
}

#[pymethods]
impl PyImpairment {
    /// No loss, no delay.
    #[staticmethod]
    fn ideal() -> Self {
        Self {
            inner: Impairment::ideal(),
        }
    }

    /// Parses and validates a TOML impairment.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        Self::from_config(ImpairmentConfig::from_toml_str(text).map_err(errors::impairment)?)
    }

    /// Reads, parses and validates a TOML impairment file.
    #[staticmethod]
    fn from_toml_path(path: PathBuf) -> PyResult<Self> {
        Self::from_config(ImpairmentConfig::from_toml_path(&path).map_err(errors::impairment)?)
    }

    /// Parses and validates a JSON impairment (same layout as the TOML).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let config: ImpairmentConfig = serde_json::from_str(text)
            .map_err(|e| PyValueError::new_err(format!("invalid impairment JSON: {e}")))?;
        Self::from_config(config)
    }

    /// The configuration as JSON.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(self.inner.config())
            .map_err(|e| PyValueError::new_err(format!("cannot serialise the impairment: {e}")))
    }

    /// Long-run share of samples lost.
    #[getter]
    fn loss_rate(&self) -> f64 {
        self.inner.loss_rate()
    }

    /// Mean length of a run of consecutive losses, samples (``None`` without loss).
    #[getter]
    fn mean_loss_burst_length(&self) -> Option<f64> {
        self.inner.mean_loss_burst_length()
    }

    /// The fates of samples ``0..n`` sent every ``period_ns`` ns, from a link seeded
    /// with ``seed``.
    #[pyo3(signature = (n, period_ns = 1_000_000, seed = 0))]
    fn schedule(
        &self,
        py: Python<'_>,
        n: usize,
        period_ns: u64,
        seed: u64,
    ) -> PyResult<PySchedule> {
        let imp = &self.inner;
        let inner = py
            .detach(|| imp.schedule(n, period_ns, seed))
            .map_err(errors::impairment)?;
        Ok(PySchedule { inner })
    }

    fn __repr__(&self) -> String {
        format!("Impairment(loss_rate={})", self.inner.loss_rate())
    }
}

/// The fates of a stream of samples sent at a fixed period: when (if ever) each
/// arrives.
#[pyclass(module = "tactile._core", name = "Schedule", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PySchedule {
    inner: Schedule,
}

/// Timeliness codes returned by `Schedule.classify`.
const ON_TIME: i8 = 0;
const LATE: i8 = 1;
const LOST: i8 = 2;

#[pymethods]
impl PySchedule {
    /// The send period, ns.
    #[getter]
    fn period_ns(&self) -> u64 {
        self.inner.period_ns()
    }

    /// Delay of each sample's earliest copy from its send time, ns, shape (n,), int64;
    /// -1 for a lost sample.
    fn delays_ns<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        self.inner
            .fates()
            .iter()
            .map(|f| f.earliest_delay_ns().map_or(-1, |d| d as i64))
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Arrival time of each sample's earliest copy from the stream start, ns, shape
    /// (n,), int64; -1 for a lost sample.
    fn arrivals_ns<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        (0..self.inner.len())
            .map(|i| self.inner.arrival_ns(i).map_or(-1, |a| a as i64))
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Whether each sample is lost, shape (n,), bool.
    fn lost<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.inner
            .fates()
            .iter()
            .map(|f| f.is_lost())
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Whether each sample has a duplicate copy, shape (n,), bool.
    fn duplicated<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.inner
            .fates()
            .iter()
            .map(|f| f.duplicate_delay_ns.is_some())
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Each sample against a latency budget from its send time: 0 on time, 1 late,
    /// 2 lost; shape (n,), int8.
    fn classify<'py>(&self, py: Python<'py>, budget_ns: u64) -> Bound<'py, PyArray1<i8>> {
        self.inner
            .classify(budget_ns)
            .into_iter()
            .map(|t| match t {
                Timeliness::OnTime => ON_TIME,
                Timeliness::Late => LATE,
                Timeliness::Lost => LOST,
            })
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// ``{"on_time": int, "late": int, "lost": int}`` against a latency budget.
    fn counts(&self, budget_ns: u64) -> std::collections::BTreeMap<&'static str, usize> {
        let c = self.inner.counts(budget_ns);
        [("on_time", c.on_time), ("late", c.late), ("lost", c.lost)]
            .into_iter()
            .collect()
    }

    /// Every arriving copy in arrival order: ``(arrival_ns, sequence, duplicate)``,
    /// three arrays of equal length (uint64, uint64, bool).
    #[allow(clippy::type_complexity)]
    fn deliveries<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Bound<'py, PyArray1<u64>>,
        Bound<'py, PyArray1<u64>>,
        Bound<'py, PyArray1<bool>>,
    ) {
        let d = self.inner.deliveries();
        (
            d.iter()
                .map(|x| x.arrival_ns)
                .collect::<Vec<_>>()
                .into_pyarray(py),
            d.iter()
                .map(|x| x.sequence)
                .collect::<Vec<_>>()
                .into_pyarray(py),
            d.iter()
                .map(|x| x.duplicate)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )
    }

    /// Share of first copies that overtake an earlier-sent sample.
    fn reordered_fraction(&self) -> f64 {
        self.inner.reordered_fraction()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Schedule(len={}, period_ns={})",
            self.inner.len(),
            self.inner.period_ns()
        )
    }
}
