//! Bindings of `tactile-signal`: channel schemas, traces and trace pairs, the
//! bilateral simulator and network impairments.

use std::path::PathBuf;

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use tactile_signal::{
    Channel, Impairment, ImpairmentConfig, Schedule, Schema, SimConfig, Simulation, Task,
    Timeliness, Trace, TracePair,
};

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

fn task_from_name(name: &str) -> PyResult<Task> {
    Task::from_name(name).ok_or_else(|| {
        PyValueError::new_err(format!(
            "unknown task {name:?}: expected one of {:?}",
            Task::ALL.iter().map(names::of).collect::<Vec<_>>()
        ))
    })
}

/// The seven tasks of the paper's data set, as kebab-case names (e.g.
/// ``"drag-max-stiffness-y"``), in the paper's order.
#[pyfunction]
pub(crate) fn tasks() -> Vec<String> {
    Task::ALL.iter().map(names::of).collect()
}

/// The simulator's parameters (device, hand, robot, environment, sensor, delay).
///
/// ``SimConfig()`` is the default (a Falcon-like device, 1 kHz, 5 ms one-way delay);
/// ``from_toml``/``from_toml_path`` override any subset of the kebab-case fields.
#[pyclass(module = "tactile._core", name = "SimConfig", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PySimConfig {
    inner: SimConfig,
}

#[pymethods]
impl PySimConfig {
    #[new]
    fn new() -> Self {
        Self {
            inner: SimConfig::default(),
        }
    }

    /// Parses a TOML document (every field optional) and validates it.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        let inner = SimConfig::from_toml_str(text).map_err(errors::sim)?;
        inner.validate().map_err(errors::sim)?;
        Ok(Self { inner })
    }

    /// Reads a TOML file (every field optional) and validates it.
    #[staticmethod]
    fn from_toml_path(path: PathBuf) -> PyResult<Self> {
        let inner = SimConfig::from_toml_path(&path).map_err(errors::sim)?;
        inner.validate().map_err(errors::sim)?;
        Ok(Self { inner })
    }

    /// The full configuration as TOML.
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.inner)
            .map_err(|e| PyValueError::new_err(format!("cannot serialise the configuration: {e}")))
    }

    /// Sample rate of both sides, Hz.
    #[getter]
    fn rate_hz(&self) -> f64 {
        self.inner.rate_hz
    }

    /// One-way channel delay, ms.
    #[getter]
    fn delay_ms(&self) -> f64 {
        self.inner.delay_ms
    }

    fn __repr__(&self) -> String {
        format!(
            "SimConfig(rate_hz={}, delay_ms={})",
            self.inner.rate_hz, self.inner.delay_ms
        )
    }
}

/// Both sides of one simulated task plus the hidden ground truth.
#[pyclass(module = "tactile._core", name = "Simulation", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PySimulation {
    inner: Simulation,
}

fn vec3s<'py>(py: Python<'py>, v: &[[f64; 3]]) -> PyResult<Out2<'py>> {
    arrays::from_rows(py, v.iter().flatten().copied().collect(), v.len(), 3)
}

#[pymethods]
impl PySimulation {
    /// The task's kebab-case name.
    #[getter]
    fn task(&self) -> String {
        names::of(&self.inner.task)
    }

    /// The paper's title of the task, e.g. ``"Drag Max Stiffness Y"``.
    #[getter]
    fn title(&self) -> String {
        self.inner.task.title().to_owned()
    }

    /// The seed it was drawn from.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// Both sides (paper-default schema, SI units, ``t0_ns = 0``).
    #[getter]
    fn pair(&self) -> PyTracePair {
        PyTracePair {
            inner: self.inner.pair.clone(),
        }
    }

    /// Operator rows: device position, velocity and rendered force.
    #[getter]
    fn operator(&self) -> PyTrace {
        PyTrace {
            inner: self.inner.pair.operator.clone(),
        }
    }

    /// Robot rows: robot position, velocity and sensed force.
    #[getter]
    fn robot(&self) -> PyTrace {
        PyTrace {
            inner: self.inner.pair.robot.clone(),
        }
    }

    /// The one-way delay in whole samples.
    #[getter]
    fn delay_samples(&self) -> usize {
        self.inner.delay_samples()
    }

    /// The operator's intended position (no tremor), m, shape (n, 3).
    #[getter]
    fn intent<'py>(&self, py: Python<'py>) -> PyResult<Out2<'py>> {
        vec3s(py, &self.inner.truth.intent)
    }

    /// The noise-free contact force on the robot, N, shape (n, 3).
    #[getter]
    fn contact_force<'py>(&self, py: Python<'py>) -> PyResult<Out2<'py>> {
        vec3s(py, &self.inner.truth.contact_force)
    }

    /// Whether the robot penetrates the floor, shape (n,), bool.
    #[getter]
    fn touch_floor<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v: Vec<bool> = self.inner.truth.touch.iter().map(|t| t.floor).collect();
        v.into_pyarray(py)
    }

    /// Whether the robot penetrates the wall, shape (n,), bool.
    #[getter]
    fn touch_wall<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v: Vec<bool> = self.inner.truth.touch.iter().map(|t| t.wall).collect();
        v.into_pyarray(py)
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Simulation(task={:?}, seed={}, len={})",
            names::of(&self.inner.task),
            self.inner.seed,
            self.inner.len()
        )
    }
}

/// Simulates ``seconds`` of ``task`` (``round(seconds * rate_hz)`` samples per side),
/// deterministic for a given ``seed``.
///
/// ``task`` is a name from ``tasks()``, a title (``"Drag Max Stiffness Y"``) or an
/// archive folder name (``"DragMaxStiffnessY"``). Raises ``SimError`` for an invalid
/// configuration or duration, or a loop that goes unstable.
#[pyfunction]
#[pyo3(signature = (task, seconds, seed = 0, config = None))]
pub(crate) fn simulate(
    py: Python<'_>,
    task: &str,
    seconds: f64,
    seed: u64,
    config: Option<&PySimConfig>,
) -> PyResult<PySimulation> {
    let task = task_from_name(task)?;
    let config = config.map_or_else(SimConfig::default, |c| c.inner);
    let inner = py
        .detach(|| tactile_signal::simulate(task, &config, seconds, seed))
        .map_err(errors::sim)?;
    Ok(PySimulation { inner })
}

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
