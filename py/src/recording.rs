//! Bindings of the MCAP recording reader of `tactile-signal`.

use std::path::PathBuf;

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use tactile_signal::{Recorded, Recording, SampleTopic};

use crate::arrays::{self, Out2};
use crate::errors;
use crate::signal::{PySchema, PyTrace};

fn topic(name: &str) -> PyResult<SampleTopic> {
    SampleTopic::ALL
        .into_iter()
        .find(|t| t.topic() == name)
        .ok_or_else(|| {
            PyKeyError::new_err(format!(
                "{name:?} is not a sample topic: expected one of {:?}",
                SampleTopic::ALL.map(SampleTopic::topic)
            ))
        })
}

/// An MCAP recording written by ``gatewayd``: the four sample topics
/// (``/operator/in``, ``/operator/out``, ``/robot/in``, ``/robot/out``), ``/events``
/// and ``/stats``.
#[pyclass(module = "tactile._core", name = "Recording", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyRecording {
    inner: Recording,
}

fn json_list<'py>(
    py: Python<'py>,
    messages: &[Recorded<serde_json::Value>],
) -> PyResult<Bound<'py, PyList>> {
    let loads = py.import("json")?.getattr("loads")?;
    let out = PyList::empty(py);
    for m in messages {
        let d = PyDict::new(py);
        d.set_item("log_time_ns", m.log_time_ns)?;
        d.set_item("publish_time_ns", m.publish_time_ns)?;
        d.set_item("value", loads.call1((m.value.to_string(),))?)?;
        out.append(d)?;
    }
    Ok(out)
}

#[pymethods]
impl PyRecording {
    /// False when the file ends without its footer (the recorder did not finish);
    /// everything up to the last complete chunk was read.
    #[getter]
    fn complete(&self) -> bool {
        self.inner.complete
    }

    /// The sample topics' names.
    #[staticmethod]
    fn sample_topics() -> Vec<&'static str> {
        SampleTopic::ALL.map(SampleTopic::topic).to_vec()
    }

    /// Topics present that are not part of the layout, with their message counts.
    #[getter]
    fn other_topics(&self) -> std::collections::BTreeMap<String, usize> {
        self.inner.other_topics.clone()
    }

    /// Channel names per side as recorded (``{"operator": [...], "robot": [...]}``);
    /// a side's list is empty in a recording that does not name them.
    #[getter]
    fn channel_names(&self) -> std::collections::BTreeMap<&'static str, Vec<String>> {
        tactile_signal::Side::ALL
            .into_iter()
            .map(|side| {
                let names = &self.inner.channel_names[usize::from(side.as_u8())];
                (side.name(), names.clone())
            })
            .collect()
    }

    /// Number of samples recorded on ``topic``.
    fn count(&self, topic: &str) -> PyResult<usize> {
        Ok(self.inner.samples(self::topic(topic)?).len())
    }

    /// The samples of ``topic`` (k of them) as a dict of arrays: ``log_time_ns``,
    /// ``source_time_ns``, ``sequence`` (uint64, (k,)), ``flags`` (uint32, (k,)),
    /// ``predictor``, ``side`` (uint8, (k,)), ``channel_count`` (uint32, (k,)), and
    /// ``values``, ``variance`` (float64, (k, c) with c the largest channel count;
    /// unused slots are 0).
    fn samples<'py>(&self, py: Python<'py>, topic: &str) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.samples(self::topic(topic)?);
        let c = s
            .iter()
            .map(|r| r.value.channel_count as usize)
            .max()
            .unwrap_or(0)
            .min(tactile_signal::MAX_CHANNELS);
        let d = PyDict::new(py);
        let col =
            |f: &dyn Fn(&Recorded<tactile_signal::Sample>) -> u64| -> Bound<'py, PyArray1<u64>> {
                s.iter().map(f).collect::<Vec<_>>().into_pyarray(py)
            };
        d.set_item("log_time_ns", col(&|r| r.log_time_ns))?;
        d.set_item("source_time_ns", col(&|r| r.value.source_time_ns))?;
        d.set_item("sequence", col(&|r| r.value.sequence))?;
        d.set_item(
            "flags",
            s.iter()
                .map(|r| r.value.flags)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "predictor",
            s.iter()
                .map(|r| r.value.predictor)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "side",
            s.iter()
                .map(|r| r.value.side)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "channel_count",
            s.iter()
                .map(|r| r.value.channel_count)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        let rows = |f: &dyn Fn(&tactile_signal::Sample) -> &[f64; tactile_signal::MAX_CHANNELS]| -> PyResult<Out2<'py>> {
            let data = s.iter().flat_map(|r| f(&r.value)[..c].iter().copied()).collect();
            arrays::from_rows(py, data, s.len(), c)
        };
        d.set_item("values", rows(&|v| &v.values)?)?;
        d.set_item("variance", rows(&|v| &v.variance)?)?;
        Ok(d)
    }

    /// The values of ``topic`` as a uniform trace in ``schema`` (samples validated
    /// against it, sequence numbers consecutive; ``t0_ns`` = first ``source_time_ns``).
    #[pyo3(signature = (topic, schema, rate_hz = 1000.0))]
    fn trace(&self, topic: &str, schema: &PySchema, rate_hz: f64) -> PyResult<PyTrace> {
        let inner = self
            .inner
            .trace(self::topic(topic)?, &schema.inner, rate_hz)
            .map_err(errors::recording)?;
        Ok(PyTrace { inner })
    }

    /// The valid samples of an ``/…/in`` topic as they arrived: sequence order,
    /// duplicates dropped, invalid samples left out. Returns a dict: ``trace``,
    /// ``gaps`` (rows whose predecessor is not the previous sample), ``missing``
    /// (sequence numbers never received), ``duplicates`` and ``rejected``.
    /// ``rate_hz = None`` measures the rate from the producer's time stamps.
    #[pyo3(signature = (topic, schema, rate_hz = None))]
    fn received_trace<'py>(
        &self,
        py: Python<'py>,
        topic: &str,
        schema: &PySchema,
        rate_hz: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let r = self
            .inner
            .received_trace(self::topic(topic)?, &schema.inner, rate_hz)
            .map_err(errors::recording)?;
        let d = PyDict::new(py);
        d.set_item("trace", PyTrace { inner: r.trace })?;
        d.set_item("gaps", r.gaps)?;
        d.set_item("missing", r.missing)?;
        d.set_item("duplicates", r.duplicates)?;
        d.set_item("rejected", r.rejected)?;
        Ok(d)
    }

    /// ``/events``: a list of ``{"log_time_ns", "publish_time_ns", "value"}``.
    #[getter]
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        json_list(py, &self.inner.events)
    }

    /// ``/stats``: a list of ``{"log_time_ns", "publish_time_ns", "value"}``.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        json_list(py, &self.inner.stats)
    }

    fn __repr__(&self) -> String {
        let counts: Vec<String> = SampleTopic::ALL
            .iter()
            .map(|t| format!("{}={}", t.topic(), self.inner.samples(*t).len()))
            .collect();
        format!(
            "Recording({}, events={}, stats={}, complete={})",
            counts.join(", "),
            self.inner.events.len(),
            self.inner.stats.len(),
            self.inner.complete
        )
    }
}

/// Reads an MCAP recording in tactile's layout. ``RecordingError`` names the file (and
/// the topic and message index of a malformed message).
#[pyfunction]
pub(crate) fn read_recording(py: Python<'_>, path: PathBuf) -> PyResult<PyRecording> {
    if path.as_os_str().is_empty() {
        return Err(PyValueError::new_err("path is empty"));
    }
    let inner = py
        .detach(|| tactile_signal::read_recording(&path))
        .map_err(errors::recording)?;
    Ok(PyRecording { inner })
}
