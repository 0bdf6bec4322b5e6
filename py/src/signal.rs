//! Bindings of `tactile-signal`: channel schemas, traces and trace pairs.

use std::path::PathBuf;

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use tactile_signal::{Channel, Schema, Trace, TracePair};

use crate::arrays::{self, ArrayIn, Out1, Out2};
use crate::errors;
use crate::names;

fn side_from_name(name: &str) -> PyResult<tactile_signal::Side> {
    name.parse().map_err(errors::schema)
}

/// One channel of a schema.
///
/// Parameters
/// ----------
/// name : str
///     Column name, e.g. ``"p_x"`` (A-Z, a-z, 0-9, _).
/// kind : str
///     ``"position"``, ``"velocity"`` or ``"force"``.
/// axis : str
///     ``"x"``, ``"y"``, ``"z"``, ``"roll"``, ``"pitch"`` or ``"yaw"``.
/// unit : str
///     Physical unit, e.g. ``"m"``, ``"m/s"``, ``"N"``.
/// limit : float
///     Physical bound on ``|value|`` in ``unit``; samples beyond it are rejected.
#[pyclass(module = "tactile._core", name = "Channel", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PyChannel {
    inner: Channel,
}

#[pymethods]
impl PyChannel {
    #[new]
    fn new(name: String, kind: &str, axis: &str, unit: String, limit: f64) -> PyResult<Self> {
        Ok(Self {
            inner: Channel {
                name,
                kind: names::parse(
                    "channel kind",
                    "\"position\", \"velocity\" or \"force\"",
                    kind,
                )?,
                axis: names::parse(
                    "axis",
                    "\"x\", \"y\", \"z\", \"roll\", \"pitch\" or \"yaw\"",
                    axis,
                )?,
                unit,
                limit,
            },
        })
    }

    /// Column name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// ``"position"``, ``"velocity"`` or ``"force"``.
    #[getter]
    fn kind(&self) -> String {
        names::of(&self.inner.kind)
    }

    /// ``"x"``, ``"y"``, ``"z"``, ``"roll"``, ``"pitch"`` or ``"yaw"``.
    #[getter]
    fn axis(&self) -> String {
        names::of(&self.inner.axis)
    }

    /// Physical unit.
    #[getter]
    fn unit(&self) -> String {
        self.inner.unit.clone()
    }

    /// Bound on ``|value|``, in ``unit``.
    #[getter]
    fn limit(&self) -> f64 {
        self.inner.limit
    }

    fn __repr__(&self) -> String {
        format!(
            "Channel(name={:?}, kind={:?}, axis={:?}, unit={:?}, limit={})",
            self.inner.name,
            names::of(&self.inner.kind),
            names::of(&self.inner.axis),
            self.inner.unit,
            self.inner.limit
        )
    }
}

/// The channels (columns) of one side's samples: data, not code.
///
/// ``Schema(side, channels)`` builds and validates one (``SchemaError`` names the
/// offending field); ``paper_default``, ``one_dof``, ``six_dof`` and the TOML loaders
/// are the usual ways in. ``side`` is ``"operator"`` or ``"robot"``.
#[pyclass(module = "tactile._core", name = "Schema", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PySchema {
    pub(crate) inner: Schema,
}

#[pymethods]
impl PySchema {
    #[new]
    fn new(side: &str, channels: Vec<PyRef<'_, PyChannel>>) -> PyResult<Self> {
        let inner = Schema {
            side: side_from_name(side)?,
            channels: channels.iter().map(|c| c.inner.clone()).collect(),
        };
        inner.validate().map_err(errors::schema)?;
        Ok(Self { inner })
    }

    /// The paper's 9 channels ``p_x p_y p_z v_x v_y v_z f_x f_y f_z`` (m, m/s, N).
    #[staticmethod]
    fn paper_default(side: &str) -> PyResult<Self> {
        Ok(Self {
            inner: Schema::paper_default(side_from_name(side)?),
        })
    }

    /// A 1-DOF device: ``p_x v_x f_x``.
    #[staticmethod]
    fn one_dof(side: &str) -> PyResult<Self> {
        Ok(Self {
            inner: Schema::one_dof(side_from_name(side)?),
        })
    }

    /// A 6-DOF device: translations and rotations.
    #[staticmethod]
    fn six_dof(side: &str) -> PyResult<Self> {
        Ok(Self {
            inner: Schema::six_dof(side_from_name(side)?),
        })
    }

    /// Parses and validates a TOML schema (``side = ...`` and ``[[channels]]`` tables).
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        Ok(Self {
            inner: Schema::from_toml_str(text).map_err(errors::schema)?,
        })
    }

    /// Reads, parses and validates a TOML schema file.
    #[staticmethod]
    fn from_toml_path(path: PathBuf) -> PyResult<Self> {
        Ok(Self {
            inner: Schema::from_toml_path(&path).map_err(errors::schema)?,
        })
    }

    /// The TOML form (``from_toml`` reads it back).
    fn to_toml(&self) -> String {
        self.inner.to_toml_string()
    }

    /// ``"operator"`` or ``"robot"``.
    #[getter]
    fn side(&self) -> String {
        names::of(&self.inner.side)
    }

    /// The channels in column order.
    #[getter]
    fn channels(&self) -> Vec<PyChannel> {
        self.inner
            .channels
            .iter()
            .map(|c| PyChannel { inner: c.clone() })
            .collect()
    }

    /// Channel names in column order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.names().map(str::to_owned).collect()
    }

    /// Qualified names in column order, e.g. ``"operator.p_x"``.
    #[getter]
    fn qualified_names(&self) -> Vec<String> {
        (0..self.inner.len())
            .filter_map(|i| self.inner.qualified_name(i))
            .collect()
    }

    /// Column index of the channel ``name``, or ``None``.
    fn index_of(&self, name: &str) -> Option<usize> {
        self.inner.index_of(name)
    }

    /// Column index of a qualified name such as ``"robot.f_z"``; ``SchemaError`` when
    /// it is malformed, on the other side, or unknown.
    fn index_of_qualified(&self, qualified: &str) -> PyResult<usize> {
        self.inner
            .index_of_qualified(qualified)
            .map_err(errors::schema)
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Schema(side={:?}, names={:?})",
            names::of(&self.inner.side),
            self.inner.names().collect::<Vec<_>>()
        )
    }
}

/// A uniformly sampled multichannel signal of one side.
///
/// Parameters
/// ----------
/// schema : Schema
///     The columns.
/// data : array_like, shape (n, channels)
///     Samples, one row per time step, in the schema's units.
/// rate_hz : float
///     Sampling rate, Hz (1000 for the paper's traces).
/// t0_ns : int
///     Time of row 0 on the producer's clock, ns; row i is at
///     ``t0_ns + round(i * 1e9 / rate_hz)``.
#[pyclass(module = "tactile._core", name = "Trace", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyTrace {
    pub(crate) inner: Trace,
}

#[pymethods]
impl PyTrace {
    #[new]
    #[pyo3(signature = (schema, data, rate_hz = 1000.0, t0_ns = 0))]
    fn new(schema: &PySchema, data: ArrayIn<'_>, rate_hz: f64, t0_ns: i64) -> PyResult<Self> {
        let m = arrays::matrix("data", "(n, channels)", &data)?;
        if m.cols != schema.inner.len() {
            return Err(PyValueError::new_err(format!(
                "data has {} columns but the schema has {} channels",
                m.cols,
                schema.inner.len()
            )));
        }
        let inner =
            Trace::new(schema.inner.clone(), rate_hz, t0_ns, m.data).map_err(errors::trace)?;
        Ok(Self { inner })
    }

    /// The channels.
    #[getter]
    fn schema(&self) -> PySchema {
        PySchema {
            inner: self.inner.schema.clone(),
        }
    }

    /// ``"operator"`` or ``"robot"``.
    #[getter]
    fn side(&self) -> String {
        names::of(&self.inner.side())
    }

    /// Sampling rate, Hz.
    #[getter]
    fn rate_hz(&self) -> f64 {
        self.inner.rate_hz
    }

    /// Time of row 0, ns.
    #[getter]
    fn t0_ns(&self) -> i64 {
        self.inner.t0_ns
    }

    /// Number of channels (columns).
    #[getter]
    fn channels(&self) -> usize {
        self.inner.channels()
    }

    /// Duration ``len / rate_hz``, s.
    #[getter]
    fn duration_s(&self) -> f64 {
        self.inner.duration_s()
    }

    /// The samples, shape (n, channels) (a copy).
    #[getter]
    fn data<'py>(&self, py: Python<'py>) -> PyResult<Out2<'py>> {
        arrays::from_rows(
            py,
            self.inner.data.clone(),
            self.inner.len(),
            self.inner.channels(),
        )
    }

    /// Row times on the producer's clock, ns, shape (n,), int64.
    fn times_ns<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        (0..self.inner.len())
            .map(|i| self.inner.time_ns(i))
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// The column of channel ``name``, shape (n,); ``KeyError`` if there is none.
    fn column<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Out1<'py>> {
        self.inner
            .column_by_name(name)
            .map(|c| arrays::from_vec(py, c))
            .ok_or_else(|| {
                pyo3::exceptions::PyKeyError::new_err(format!(
                    "no channel {name:?} in the trace (channels: {:?})",
                    self.inner.schema.names().collect::<Vec<_>>()
                ))
            })
    }

    /// Rows ``start..stop`` as a new trace (``t0_ns`` shifted accordingly).
    fn slice(&self, start: usize, stop: usize) -> PyResult<Self> {
        let inner = self.inner.slice(start..stop).map_err(errors::trace)?;
        Ok(Self { inner })
    }

    /// The columns ``schema`` names, as a trace of that schema (a 1-DOF
    /// view of a 3-DOF trace, say); raises ``TraceError`` naming a channel
    /// the trace lacks, or the other side.
    fn view(&self, schema: &PySchema) -> PyResult<Self> {
        let inner = self.inner.view(&schema.inner).map_err(errors::trace)?;
        Ok(Self { inner })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Trace(side={:?}, len={}, channels={}, rate_hz={})",
            names::of(&self.inner.side()),
            self.inner.len(),
            self.inner.channels(),
            self.inner.rate_hz
        )
    }
}

/// The operator and robot traces of one recording, same rate and length.
#[pyclass(module = "tactile._core", name = "TracePair", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyTracePair {
    pub(crate) inner: TracePair,
}

#[pymethods]
impl PyTracePair {
    #[new]
    fn new(operator: &PyTrace, robot: &PyTrace) -> PyResult<Self> {
        let inner =
            TracePair::new(operator.inner.clone(), robot.inner.clone()).map_err(errors::trace)?;
        Ok(Self { inner })
    }

    /// The operator side.
    #[getter]
    fn operator(&self) -> PyTrace {
        PyTrace {
            inner: self.inner.operator.clone(),
        }
    }

    /// The robot side.
    #[getter]
    fn robot(&self) -> PyTrace {
        PyTrace {
            inner: self.inner.robot.clone(),
        }
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!("TracePair(len={})", self.inner.len())
    }
}
