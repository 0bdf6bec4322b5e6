//! Bindings of `tactile-sim`'s bilateral simulator: tasks, configuration,
//! simulations.

use std::path::PathBuf;

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use tactile_sim::{SimConfig, Simulation, Task};

use crate::arrays::{self, Out2};
use crate::errors;
use crate::names;
use crate::signal::{PyTrace, PyTracePair};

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
        .detach(|| tactile_sim::simulate(task, &config, seconds, seed))
        .map_err(errors::sim)?;
    Ok(PySimulation { inner })
}
