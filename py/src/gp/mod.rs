//! Bindings of `tactile-gp`: hyperparameters, the batch posterior, the
//! marginal-likelihood optimiser and the sliding-window online GP.

mod online;
mod posterior;

pub(crate) use online::PyOnlineGp;
pub(crate) use posterior::{PyGaussianProcess, PyOptimiseReport};

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use tactile_gp::{FitOptions, Hyperparameters, JitterPolicy, Kernel, TargetScaling};

use crate::arrays::{self, ArrayIn, Out1};
use crate::errors;
use crate::names;

fn kernel_from_name(name: &str) -> PyResult<Kernel> {
    names::parse(
        "kernel",
        "\"squared-exponential\", \"matern32\" or \"matern52\"",
        name,
    )
}

fn kernel_name(kernel: Kernel) -> String {
    names::of(&kernel)
}

/// Kernel hyperparameters of a Gaussian process, in natural (not log) units.
///
/// Parameters
/// ----------
/// kernel : str
///     ``"squared-exponential"``, ``"matern32"`` or ``"matern52"``.
/// signal_variance : float
///     Signal variance sigma_f^2 > 0, in squared (possibly standardised) target units.
/// length_scales : array_like, shape (1,) or (d,)
///     One shared length scale (isotropic) or one per input dimension (ARD), > 0, in
///     input units.
/// noise_variance : float
///     Gaussian observation-noise variance sigma_n^2 >= 0, in squared target units.
///
/// Values are validated when a model is fitted (a bad value raises ``GpError``).
#[pyclass(module = "tactile._core", name = "Hyperparameters", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PyHyperparameters {
    pub(crate) inner: Hyperparameters,
}

#[pymethods]
impl PyHyperparameters {
    #[new]
    #[pyo3(signature = (kernel, signal_variance, length_scales, noise_variance))]
    fn new(
        kernel: &str,
        signal_variance: f64,
        length_scales: ArrayIn<'_>,
        noise_variance: f64,
    ) -> PyResult<Self> {
        let view = length_scales.as_array();
        let length_scales = match view.ndim() {
            0 | 1 => view.iter().copied().collect(),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "length_scales must be a scalar or a 1-D array, got shape {}",
                    arrays::shape(view.shape())
                )));
            }
        };
        Ok(Self {
            inner: Hyperparameters {
                kernel: kernel_from_name(kernel)?,
                signal_variance,
                noise_variance,
                length_scales,
            },
        })
    }

    /// Hyperparameters from the log vector
    /// ``theta = [ln sigma_f^2, ln l_1, ..., ln l_m, ln sigma_n^2]`` (length m + 2).
    #[staticmethod]
    fn from_log_vector(kernel: &str, theta: ArrayIn<'_>) -> PyResult<Self> {
        let theta = arrays::vector("theta", &theta)?;
        let inner = Hyperparameters::from_log_vector(kernel_from_name(kernel)?, &theta)
            .map_err(errors::gp)?;
        Ok(Self { inner })
    }

    /// Hyperparameters from their JSON form (as written by ``to_json``).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let inner = serde_json::from_str(text)
            .map_err(|e| PyValueError::new_err(format!("invalid hyperparameter JSON: {e}")))?;
        Ok(Self { inner })
    }

    /// The JSON form: ``{"kernel", "signal-variance", "noise-variance", "length-scales"}``.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner)
            .map_err(|e| PyValueError::new_err(format!("cannot serialise hyperparameters: {e}")))
    }

    /// ``theta = [ln sigma_f^2, ln l_1, ..., ln l_m, ln sigma_n^2]``, shape (m + 2,)
    /// (scikit-learn's ``kernel.theta`` order).
    fn to_log_vector<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.to_log_vector())
    }

    /// The covariance family: ``"squared-exponential"``, ``"matern32"`` or ``"matern52"``.
    #[getter]
    fn kernel(&self) -> String {
        kernel_name(self.inner.kernel)
    }

    /// Signal variance sigma_f^2.
    #[getter]
    fn signal_variance(&self) -> f64 {
        self.inner.signal_variance
    }

    /// Observation-noise variance sigma_n^2.
    #[getter]
    fn noise_variance(&self) -> f64 {
        self.inner.noise_variance
    }

    /// Length scales, shape (1,) (isotropic) or (d,) (ARD).
    #[getter]
    fn length_scales<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.length_scales.clone())
    }

    fn __repr__(&self) -> String {
        format!(
            "Hyperparameters(kernel={:?}, signal_variance={}, length_scales={:?}, noise_variance={})",
            kernel_name(self.inner.kernel),
            self.inner.signal_variance,
            self.inner.length_scales,
            self.inner.noise_variance
        )
    }
}

fn fit_options(standardise: bool) -> FitOptions {
    FitOptions {
        target_scaling: if standardise {
            TargetScaling::Standardise
        } else {
            TargetScaling::Identity
        },
        jitter: JitterPolicy::default(),
    }
}
