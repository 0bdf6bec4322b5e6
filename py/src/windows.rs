//! Bindings of supervised windows, the chronological split, normalisation
//! statistics and the evaluation metrics of `tactile-signal`.

use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray1, PyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tactile_signal::{
    ChannelStats, Metrics, MetricsReport, Normalisation, Split, SplitFractions, SupervisedData,
    WindowSpec, Windows,
};

use crate::arrays::{self, ArrayIn, Out1};
use crate::errors;
use crate::signal::PyTrace;

type Range = (usize, usize);

fn range(r: &std::ops::Range<usize>) -> Range {
    (r.start, r.end)
}

/// Row ranges ``(train, validation, test)``, each ``(start, stop)``, of a chronological
/// split of ``rows`` rows: train ``[0, floor(n*train))``, then validation, then the rest.
#[pyfunction]
#[pyo3(signature = (rows, train = 0.70, validation = 0.15))]
pub(crate) fn chronological_split(
    rows: usize,
    train: f64,
    validation: f64,
) -> PyResult<(Range, Range, Range)> {
    let s =
        Split::chronological(rows, SplitFractions { train, validation }).map_err(errors::window)?;
    Ok((range(&s.train), range(&s.validation), range(&s.test)))
}

/// Per-channel ``z = (x - mean) / std`` fitted on training rows only (a channel with
/// training std below 1e-12 gets std 1).
#[pyclass(module = "tactile._core", name = "Normalisation", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyNormalisation {
    inner: Normalisation,
}

#[pymethods]
impl PyNormalisation {
    /// Explicit statistics, both shape (channels,).
    #[new]
    fn new(mean: ArrayIn<'_>, std: ArrayIn<'_>) -> PyResult<Self> {
        let mean = arrays::vector("mean", &mean)?;
        let std = arrays::vector("std", &std)?;
        if mean.len() != std.len() {
            return Err(PyValueError::new_err(format!(
                "mean has {} channels, std {}",
                mean.len(),
                std.len()
            )));
        }
        Ok(Self {
            inner: Normalisation { mean, std },
        })
    }

    /// Fits on rows ``start..stop`` of ``trace`` (normally the training split).
    #[staticmethod]
    fn fit(trace: &PyTrace, start: usize, stop: usize) -> PyResult<Self> {
        let inner = Normalisation::fit(&trace.inner, start..stop).map_err(errors::window)?;
        Ok(Self { inner })
    }

    /// Training mean per channel, shape (channels,).
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.mean.clone())
    }

    /// Training standard deviation per channel (population), shape (channels,).
    #[getter]
    fn std<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.std.clone())
    }

    fn __repr__(&self) -> String {
        format!("Normalisation(channels={})", self.inner.mean.len())
    }
}

fn spec(
    channels: usize,
    history: usize,
    horizon: usize,
    inputs: Option<Vec<usize>>,
    stride: usize,
) -> WindowSpec {
    WindowSpec {
        history,
        horizon,
        inputs: inputs.unwrap_or_else(|| (0..channels).collect()),
        stride,
    }
}

type WindowArrays<'py> = (
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray1<usize>>,
);

fn window_arrays<'py>(py: Python<'py>, w: Windows) -> PyResult<WindowArrays<'py>> {
    let k = w.len();
    let shape_err =
        |e: numpy::ndarray::ShapeError| PyValueError::new_err(format!("internal shape error: {e}"));
    let inputs = Array3::from_shape_vec((k, w.spec.history, w.spec.inputs.len()), w.inputs)
        .map_err(shape_err)?;
    let targets =
        Array3::from_shape_vec((k, w.spec.horizon, w.channels), w.targets).map_err(shape_err)?;
    Ok((
        inputs.into_pyarray(py),
        targets.into_pyarray(py),
        w.target_rows.into_pyarray(py),
    ))
}

/// Supervised windows from rows ``start..stop`` of ``trace``: window k's input is the
/// ``history`` rows of the ``inputs`` channels (default all) starting at
/// ``start + k*stride``, its target the next ``horizon`` rows of all channels.
///
/// Returns ``(inputs, targets, target_rows)``: shapes (k, history, len(inputs)),
/// (k, horizon, channels) and (k,) (row of each window's first target), normalised
/// with ``normalisation`` when given.
#[pyfunction]
#[pyo3(signature = (trace, start, stop, history, horizon, *, inputs = None, stride = 1, normalisation = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn windows<'py>(
    py: Python<'py>,
    trace: &PyTrace,
    start: usize,
    stop: usize,
    history: usize,
    horizon: usize,
    inputs: Option<Vec<usize>>,
    stride: usize,
    normalisation: Option<&PyNormalisation>,
) -> PyResult<WindowArrays<'py>> {
    let t = &trace.inner;
    let spec = spec(t.channels(), history, horizon, inputs, stride);
    let norm = normalisation.map(|n| &n.inner);
    let w = py
        .detach(|| tactile_signal::windows(t, start..stop, &spec, norm))
        .map_err(errors::window)?;
    window_arrays(py, w)
}

/// Inputs, targets, each window's first row, and the windows dropped for gaps.
type GapWindows<'py> = (
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray1<usize>>,
    usize,
);

/// ``windows`` with none spanning a gap: ``gaps`` are rows whose predecessor is not
/// the previous sample (``Recording.received_trace``). Returns ``(inputs, targets,
/// target_rows, dropped)``, ``dropped`` the windows of the stride grid cut for gaps.
#[pyfunction]
#[pyo3(signature = (trace, start, stop, history, horizon, gaps, *, inputs = None, stride = 1, normalisation = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn windows_between_gaps<'py>(
    py: Python<'py>,
    trace: &PyTrace,
    start: usize,
    stop: usize,
    history: usize,
    horizon: usize,
    gaps: Vec<usize>,
    inputs: Option<Vec<usize>>,
    stride: usize,
    normalisation: Option<&PyNormalisation>,
) -> PyResult<GapWindows<'py>> {
    let t = &trace.inner;
    let spec = spec(t.channels(), history, horizon, inputs, stride);
    let norm = normalisation.map(|n| &n.inner);
    let (w, dropped) = py
        .detach(|| tactile_signal::windows_between_gaps(t, start..stop, &spec, norm, &gaps))
        .map_err(errors::window)?;
    let (i, tg, rows) = window_arrays(py, w)?;
    Ok((i, tg, rows, dropped))
}

/// The paper's protocol in one call: a chronological split, the normalisation fitted on
/// the training rows, and normalised windows of each split.
///
/// Returns a dict: ``split`` (``(train, validation, test)`` row ranges),
/// ``normalisation``, and ``train``/``validation``/``test``, each an
/// ``(inputs, targets, target_rows)`` tuple as ``windows`` returns.
#[pyfunction]
#[pyo3(signature = (trace, history, horizon, *, inputs = None, stride = 1, train = 0.70, validation = 0.15))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn supervised<'py>(
    py: Python<'py>,
    trace: &PyTrace,
    history: usize,
    horizon: usize,
    inputs: Option<Vec<usize>>,
    stride: usize,
    train: f64,
    validation: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let t = &trace.inner;
    let spec = spec(t.channels(), history, horizon, inputs, stride);
    let data = py
        .detach(|| SupervisedData::new(t, &spec, SplitFractions { train, validation }))
        .map_err(errors::window)?;
    let d = PyDict::new(py);
    let s = &data.split;
    d.set_item(
        "split",
        (range(&s.train), range(&s.validation), range(&s.test)),
    )?;
    d.set_item(
        "normalisation",
        PyNormalisation {
            inner: data.normalisation.clone(),
        },
    )?;
    d.set_item("train", window_arrays(py, data.train)?)?;
    d.set_item("validation", window_arrays(py, data.validation)?)?;
    d.set_item("test", window_arrays(py, data.test)?)?;
    Ok(d)
}

/// Training-split statistics per channel (mean, population std, 1st and 99th
/// percentiles) that the metrics scale by.
#[pyclass(module = "tactile._core", name = "ChannelStats", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyChannelStats {
    inner: Vec<ChannelStats>,
}

#[pymethods]
impl PyChannelStats {
    /// Explicit statistics, each shape (channels,).
    #[new]
    fn new(
        mean: ArrayIn<'_>,
        std: ArrayIn<'_>,
        p1: ArrayIn<'_>,
        p99: ArrayIn<'_>,
    ) -> PyResult<Self> {
        let (mean, std) = (arrays::vector("mean", &mean)?, arrays::vector("std", &std)?);
        let (p1, p99) = (arrays::vector("p1", &p1)?, arrays::vector("p99", &p99)?);
        if [std.len(), p1.len(), p99.len()]
            .iter()
            .any(|&l| l != mean.len())
        {
            return Err(PyValueError::new_err(
                "mean, std, p1 and p99 must have the same length",
            ));
        }
        let inner = (0..mean.len())
            .map(|c| ChannelStats {
                mean: mean[c],
                std: std[c],
                p1: p1[c],
                p99: p99[c],
            })
            .collect();
        Ok(Self { inner })
    }

    /// Statistics of every channel over rows ``start..stop`` of ``trace`` (normally the
    /// training split).
    #[staticmethod]
    fn from_trace(trace: &PyTrace, start: usize, stop: usize) -> PyResult<Self> {
        let inner = ChannelStats::from_trace(&trace.inner, start..stop).map_err(errors::metrics)?;
        Ok(Self { inner })
    }

    /// Statistics of each column of ``values`` (shape (n, channels)).
    #[staticmethod]
    fn from_values(values: ArrayIn<'_>) -> PyResult<Self> {
        let m = arrays::matrix("values", "(n, channels)", &values)?;
        let inner = (0..m.cols)
            .map(|c| {
                let col: Vec<f64> = (0..m.rows).map(|i| m.data[i * m.cols + c]).collect();
                ChannelStats::from_values(&col)
            })
            .collect::<Result<_, _>>()
            .map_err(errors::metrics)?;
        Ok(Self { inner })
    }

    /// Mean per channel, shape (channels,).
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.iter().map(|s| s.mean).collect())
    }

    /// Population standard deviation per channel, shape (channels,).
    #[getter]
    fn std<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.iter().map(|s| s.std).collect())
    }

    /// 1st percentile per channel, shape (channels,).
    #[getter]
    fn p1<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.iter().map(|s| s.p1).collect())
    }

    /// 99th percentile per channel, shape (channels,).
    #[getter]
    fn p99<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.iter().map(|s| s.p99).collect())
    }

    /// The ``acc_range`` tolerance ``0.1 * (P99 - P1)`` per channel, shape (channels,).
    #[getter]
    fn range_tolerance<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(
            py,
            self.inner
                .iter()
                .map(ChannelStats::range_tolerance)
                .collect(),
        )
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!("ChannelStats(channels={})", self.inner.len())
    }
}

fn metrics_dict<'py>(py: Python<'py>, m: &Metrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("count", m.count)?;
    d.set_item("acc_rel", m.acc_rel)?;
    d.set_item("acc_range", m.acc_range)?;
    d.set_item("rmse", m.rmse)?;
    d.set_item("nrmse", m.nrmse)?;
    d.set_item("nlpd", m.nlpd)?;
    d.set_item("coverage_95", m.coverage_95)?;
    Ok(d)
}

fn report_dict<'py>(
    py: Python<'py>,
    r: &MetricsReport,
    steps: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let list = |ms: &[Metrics]| -> PyResult<Vec<Bound<'py, PyDict>>> {
        ms.iter().map(|m| metrics_dict(py, m)).collect()
    };
    d.set_item("overall", metrics_dict(py, &r.overall)?)?;
    d.set_item("per_channel", list(&r.per_channel)?)?;
    d.set_item("per_step", list(&r.per_step)?)?;
    let channels = r.per_channel.len().max(1);
    let grid: Vec<Vec<Bound<'py, PyDict>>> = r
        .per_step_channel
        .chunks(channels)
        .take(steps)
        .map(list)
        .collect::<PyResult<_>>()?;
    d.set_item("per_step_channel", grid)?;
    Ok(d)
}

/// Scores n forecasts of ``steps`` rows against the truth: ``truth``, ``mean`` (and
/// ``variance``, for NLPD and 95 % coverage) of shape (n, steps, channels), with the
/// training-split ``stats``.
///
/// Returns a dict: ``overall`` (mean over channels), ``per_channel`` (list of
/// ``channels``), ``per_step`` (list of ``steps``) and ``per_step_channel`` (``steps``
/// lists of ``channels``), each entry a dict with ``count``, ``acc_rel``, ``acc_range``
/// (shares in [0, 1]), ``rmse``, ``nrmse``, ``nlpd`` and ``coverage_95`` (``None``
/// without variances).
#[pyfunction]
#[pyo3(signature = (truth, mean, stats, variance = None))]
pub(crate) fn score_forecasts<'py>(
    py: Python<'py>,
    truth: ArrayIn<'py>,
    mean: ArrayIn<'py>,
    stats: &PyChannelStats,
    variance: Option<ArrayIn<'py>>,
) -> PyResult<Bound<'py, PyDict>> {
    let shape = truth.as_array().shape().to_vec();
    if shape.len() != 3 || shape[2] != stats.inner.len() {
        return Err(PyValueError::new_err(format!(
            "truth must have shape (n, steps, {}), got {}",
            stats.inner.len(),
            arrays::shape(&shape)
        )));
    }
    for (name, a) in [("mean", Some(&mean)), ("variance", variance.as_ref())] {
        if let Some(a) = a
            && a.as_array().shape() != shape.as_slice()
        {
            return Err(PyValueError::new_err(format!(
                "{name} has shape {}, truth {}",
                arrays::shape(a.as_array().shape()),
                arrays::shape(&shape)
            )));
        }
    }
    let flat = |a: &ArrayIn<'_>| a.as_array().iter().copied().collect::<Vec<f64>>();
    let (t, m) = (flat(&truth), flat(&mean));
    let v = variance.as_ref().map(flat);
    let steps = shape[1];
    let s = &stats.inner;
    let report = py
        .detach(|| tactile_signal::evaluate(&t, &m, v.as_deref(), steps, s))
        .map_err(errors::metrics)?;
    report_dict(py, &report, steps)
}
