//! The sliding-window online GP.

use std::collections::VecDeque;

use pyo3::prelude::*;
use tactile_gp::{OnlineGp, PredictWorkspace, SampleId};

use super::posterior::optimise_options;
use super::{PyGaussianProcess, PyHyperparameters, PyOptimiseReport, fit_options};
use crate::arrays::{self, ArrayIn, Out1, Out2};
use crate::errors;
/// A GP posterior over a sliding window of the most recent samples, updated in O(n^2)
/// per change (Cholesky extend, downdate, target replacement) instead of refactorised.
///
/// Parameters
/// ----------
/// hyperparameters : Hyperparameters
/// input_dim : int
///     d, the length of each input ``x``.
/// outputs : int
///     p, the length of each target ``y``.
/// capacity : int
///     Largest number of samples kept; a push into a full window evicts the oldest.
/// standardise : bool
///     Standardise targets by the window's statistics at each hyperparameter change.
///
/// Each pushed sample gets an integer handle (0, 1, 2, ... in push order, never reused).
#[pyclass(module = "tactile._core", name = "OnlineGaussianProcess")]
#[derive(Debug)]
pub(crate) struct PyOnlineGp {
    inner: OnlineGp,
    workspace: PredictWorkspace,
    // `SampleId` cannot be built from an integer outside tactile-gp, so the handles of
    // the samples in the window are kept here, oldest first, to map Python's integers back.
    ids: VecDeque<SampleId>,
}

impl PyOnlineGp {
    /// Drops handles of samples the window evicted (always the oldest), including an
    /// eviction done by a push that then failed.
    fn sync_ids(&mut self) {
        while self.ids.len() > self.inner.len() {
            self.ids.pop_front();
        }
    }

    fn lookup(&self, id: u64) -> PyResult<SampleId> {
        self.ids
            .iter()
            .copied()
            .find(|s| s.get() == id)
            .ok_or_else(|| {
                let next = self.inner.next_id().get();
                let oldest = self.ids.front().map_or(next, |s| s.get());
                errors::gp(tactile_gp::GpError::UnknownSample { id, oldest, next })
            })
    }
}

#[pymethods]
impl PyOnlineGp {
    #[new]
    #[pyo3(signature = (hyperparameters, input_dim, outputs, capacity, *, standardise = false))]
    fn new(
        hyperparameters: &PyHyperparameters,
        input_dim: usize,
        outputs: usize,
        capacity: usize,
        standardise: bool,
    ) -> PyResult<Self> {
        let inner = OnlineGp::new(
            hyperparameters.inner.clone(),
            input_dim,
            outputs,
            capacity,
            fit_options(standardise),
        )
        .map_err(errors::gp)?;
        Ok(Self {
            workspace: inner.workspace(),
            inner,
            ids: VecDeque::new(),
        })
    }

    /// Appends a sample (``x`` shape (d,), ``y`` shape (p,)), evicting the oldest when
    /// full; returns its handle.
    fn push(&mut self, x: ArrayIn<'_>, y: ArrayIn<'_>) -> PyResult<u64> {
        let x = arrays::vector("x", &x)?;
        let y = arrays::vector("y", &y)?;
        let pushed = self.inner.push(&x, &y);
        if let Ok(id) = pushed {
            self.ids.push_back(id);
        }
        self.sync_ids();
        Ok(pushed.map_err(errors::gp)?.get())
    }

    /// Removes the oldest sample; returns its handle. Raises ``GpError`` when empty.
    fn pop_oldest(&mut self) -> PyResult<u64> {
        let id = self.inner.pop_oldest().map_err(errors::gp)?;
        self.sync_ids();
        Ok(id.get())
    }

    /// Replaces the target of the sample with handle ``id`` by ``y`` (shape (p,)), e.g. a
    /// late true sample replacing a provisional prediction; no refactorisation.
    fn replace_target(&mut self, id: u64, y: ArrayIn<'_>) -> PyResult<()> {
        let y = arrays::vector("y", &y)?;
        let sid = self.lookup(id)?;
        self.inner.replace_target(sid, &y).map_err(errors::gp)
    }

    /// ``(mean, variance)`` at one test point ``x`` (shape (d,)): both shape (p,), latent
    /// variance in target units^2.
    fn predict_one<'py>(
        &mut self,
        py: Python<'py>,
        x: ArrayIn<'py>,
    ) -> PyResult<(Out1<'py>, Out1<'py>)> {
        let x = arrays::vector("x", &x)?;
        let p = self.inner.outputs();
        let mut mean = vec![0.0; p];
        let mut variance = vec![0.0; p];
        self.inner
            .predict_one_into(&x, &mut self.workspace, &mut mean, &mut variance)
            .map_err(errors::gp)?;
        Ok((arrays::from_vec(py, mean), arrays::from_vec(py, variance)))
    }

    /// Replaces the hyperparameters and refactorises the window (O(n^3)).
    fn set_hyperparameters(&mut self, hyperparameters: &PyHyperparameters) -> PyResult<()> {
        self.inner
            .set_hyperparameters(hyperparameters.inner.clone())
            .map_err(errors::gp)
    }

    /// Fits the hyperparameters to the window by maximising the log marginal likelihood
    /// (from the current values; options as ``GaussianProcess.optimise``) and refactorises.
    #[pyo3(signature = (
        *, restarts = 2, seed = 0, max_iterations = 200, gradient_tolerance = 1e-5,
        relative_tolerance = 1e-10, signal_variance_bounds = (1e-5, 1e5),
        length_scale_bounds = (1e-5, 1e5), noise_variance_bounds = (1e-8, 1e5)
    ))]
    #[allow(clippy::too_many_arguments)]
    fn refit_hyperparameters(
        &mut self,
        py: Python<'_>,
        restarts: usize,
        seed: u64,
        max_iterations: usize,
        gradient_tolerance: f64,
        relative_tolerance: f64,
        signal_variance_bounds: (f64, f64),
        length_scale_bounds: (f64, f64),
        noise_variance_bounds: (f64, f64),
    ) -> PyResult<PyOptimiseReport> {
        let options = optimise_options(
            restarts,
            seed,
            max_iterations,
            gradient_tolerance,
            relative_tolerance,
            signal_variance_bounds,
            length_scale_bounds,
            noise_variance_bounds,
        );
        let inner = &mut self.inner;
        let report = py
            .detach(|| inner.refit_hyperparameters(&options))
            .map_err(errors::gp)?;
        Ok(PyOptimiseReport { inner: report })
    }

    /// A batch ``GaussianProcess`` on the current window (what every update equals).
    fn to_fitted(&self) -> PyResult<PyGaussianProcess> {
        let inner = self.inner.to_fitted().map_err(errors::gp)?;
        Ok(PyGaussianProcess { inner })
    }

    /// Log marginal likelihood of the window's (standardised) targets.
    fn log_marginal_likelihood(&self) -> f64 {
        self.inner.log_marginal_likelihood()
    }

    /// Handles of the samples in the window, oldest first.
    #[getter]
    fn ids(&self) -> Vec<u64> {
        self.ids.iter().map(|s| s.get()).collect()
    }

    /// Largest number of samples kept.
    #[getter]
    fn capacity(&self) -> usize {
        self.inner.capacity()
    }

    /// Input dimension d.
    #[getter]
    fn input_dim(&self) -> usize {
        self.inner.input_dim()
    }

    /// Output count p.
    #[getter]
    fn outputs(&self) -> usize {
        self.inner.outputs()
    }

    /// The current hyperparameters.
    #[getter]
    fn hyperparameters(&self) -> PyHyperparameters {
        PyHyperparameters {
            inner: self.inner.hyperparameters().clone(),
        }
    }

    /// Jitter in use on the kernel diagonal (besides sigma_n^2).
    #[getter]
    fn jitter(&self) -> f64 {
        self.inner.jitter()
    }

    /// Window inputs, oldest first, shape (len, d).
    #[getter]
    fn inputs<'py>(&self, py: Python<'py>) -> Out2<'py> {
        arrays::from_mat(py, self.inner.inputs())
    }

    /// Window targets, oldest first, shape (len, p), target units.
    #[getter]
    fn targets<'py>(&self, py: Python<'py>) -> Out2<'py> {
        arrays::from_mat(py, self.inner.targets())
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "OnlineGaussianProcess(len={}, capacity={}, input_dim={}, outputs={})",
            self.inner.len(),
            self.inner.capacity(),
            self.inner.input_dim(),
            self.inner.outputs()
        )
    }
}
