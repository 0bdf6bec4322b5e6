//! Bindings of `tactile-gp`: hyperparameters, the batch posterior, the
//! marginal-likelihood optimiser and the sliding-window online GP.

use std::collections::VecDeque;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use tactile_gp::{
    FitOptions, FittedGp, GpRegressor, HyperparameterBounds, Hyperparameters, JitterPolicy, Kernel,
    OnlineGp, OptimiseOptions, OptimiseReport, PredictWorkspace, SampleId, TargetScaling,
};

use crate::arrays::{self, ArrayIn, Out1, Out2, Out3};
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

/// What the marginal-likelihood optimisation did at each start.
#[pyclass(module = "tactile._core", name = "OptimiseReport", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyOptimiseReport {
    inner: OptimiseReport,
}

#[pymethods]
impl PyOptimiseReport {
    /// Index of the start with the highest log marginal likelihood.
    #[getter]
    fn best(&self) -> usize {
        self.inner.best
    }

    /// Number of starts (the initial hyperparameters first).
    #[getter]
    fn starts(&self) -> usize {
        self.inner.starts.len()
    }

    /// Final log marginal likelihood of each start, shape (starts,); -inf when a start
    /// never had a finite likelihood.
    #[getter]
    fn log_marginal_likelihoods<'py>(&self, py: Python<'py>) -> Out1<'py> {
        let v = self
            .inner
            .starts
            .iter()
            .map(|s| s.log_marginal_likelihood)
            .collect();
        arrays::from_vec(py, v)
    }

    /// Initial log hyperparameters of each start (clamped to the bounds), shape (starts, m + 2).
    #[getter]
    fn initial_thetas<'py>(&self, py: Python<'py>) -> PyResult<Out2<'py>> {
        let k = self.inner.starts.first().map_or(0, |s| s.initial.len());
        let data = self
            .inner
            .starts
            .iter()
            .flat_map(|s| s.initial.iter().copied())
            .collect();
        arrays::from_rows(py, data, self.inner.starts.len(), k)
    }

    /// Final log hyperparameters of each start, shape (starts, m + 2).
    #[getter]
    fn thetas<'py>(&self, py: Python<'py>) -> PyResult<Out2<'py>> {
        let k = self.inner.starts.first().map_or(0, |s| s.theta.len());
        let data = self
            .inner
            .starts
            .iter()
            .flat_map(|s| s.theta.iter().copied())
            .collect();
        arrays::from_rows(py, data, self.inner.starts.len(), k)
    }

    /// Iterations taken by each start.
    #[getter]
    fn iterations(&self) -> Vec<usize> {
        self.inner.starts.iter().map(|s| s.iterations).collect()
    }

    /// Likelihood evaluations of each start.
    #[getter]
    fn evaluations(&self) -> Vec<usize> {
        self.inner.starts.iter().map(|s| s.evaluations).collect()
    }

    /// Whether a tolerance (not the iteration limit or a failed line search) stopped each start.
    #[getter]
    fn converged(&self) -> Vec<bool> {
        self.inner.starts.iter().map(|s| s.converged).collect()
    }

    fn __repr__(&self) -> String {
        let best = &self.inner.starts[self.inner.best];
        format!(
            "OptimiseReport(starts={}, best={}, log_marginal_likelihood={})",
            self.inner.starts.len(),
            self.inner.best,
            best.log_marginal_likelihood
        )
    }
}

#[allow(clippy::too_many_arguments)]
fn optimise_options(
    restarts: usize,
    seed: u64,
    max_iterations: usize,
    gradient_tolerance: f64,
    relative_tolerance: f64,
    signal_variance_bounds: (f64, f64),
    length_scale_bounds: (f64, f64),
    noise_variance_bounds: (f64, f64),
) -> OptimiseOptions {
    OptimiseOptions {
        bounds: HyperparameterBounds {
            signal_variance: signal_variance_bounds,
            length_scale: length_scale_bounds,
            noise_variance: noise_variance_bounds,
        },
        restarts,
        seed,
        max_iterations,
        gradient_tolerance,
        relative_tolerance,
        ..OptimiseOptions::default()
    }
}

/// A Gaussian-process posterior over a fixed training set (multi-output: the p target
/// columns share one kernel and one Cholesky factor).
///
/// Build one with ``GaussianProcess.fit`` (fixed hyperparameters) or
/// ``GaussianProcess.optimise`` (hyperparameters maximising the log marginal likelihood).
/// Arrays are float64: inputs ``x`` of shape (n, d), targets ``y`` of shape (n, p).
#[pyclass(module = "tactile._core", name = "GaussianProcess", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyGaussianProcess {
    pub(crate) inner: FittedGp,
}

#[pymethods]
impl PyGaussianProcess {
    /// Fits the posterior for fixed hyperparameters.
    ///
    /// ``x``: training inputs, shape (n, d); ``y``: targets, shape (n, p). With
    /// ``standardise=True`` each target column is centred and scaled by its mean and
    /// standard deviation first (scikit-learn's ``normalize_y=True``); predictions are
    /// always in target units. Raises ``GpError`` on empty, non-finite or mismatched
    /// data, invalid hyperparameters, or a kernel matrix that stays non-positive-definite.
    #[staticmethod]
    #[pyo3(signature = (x, y, hyperparameters, *, standardise = false))]
    fn fit(
        py: Python<'_>,
        x: ArrayIn<'_>,
        y: ArrayIn<'_>,
        hyperparameters: &PyHyperparameters,
        standardise: bool,
    ) -> PyResult<Self> {
        let x = arrays::matrix("x", "(n, d)", &x)?;
        let y = arrays::matrix("y", "(n, p)", &y)?;
        let regressor = GpRegressor::new(hyperparameters.inner.clone(), fit_options(standardise));
        let inner = py
            .detach(|| regressor.fit(x.view(), y.view()))
            .map_err(errors::gp)?;
        Ok(Self { inner })
    }

    /// Fits the hyperparameters by maximising the log marginal likelihood (projected
    /// L-BFGS in log space within the bounds, from ``initial`` and ``restarts`` further
    /// seeded starts), then the posterior with the best.
    ///
    /// ``x``: shape (n, d); ``y``: shape (n, p). ``initial`` fixes the kernel family and
    /// whether length scales are isotropic (1) or ARD (d). Bounds are (lower, upper) in
    /// natural units; lower == upper holds a group fixed. Returns the model and a report
    /// of every start.
    #[staticmethod]
    #[pyo3(signature = (
        x, y, initial, *, standardise = false, restarts = 2, seed = 0, max_iterations = 200,
        gradient_tolerance = 1e-5, relative_tolerance = 1e-10,
        signal_variance_bounds = (1e-5, 1e5), length_scale_bounds = (1e-5, 1e5),
        noise_variance_bounds = (1e-8, 1e5)
    ))]
    #[allow(clippy::too_many_arguments)]
    fn optimise(
        py: Python<'_>,
        x: ArrayIn<'_>,
        y: ArrayIn<'_>,
        initial: &PyHyperparameters,
        standardise: bool,
        restarts: usize,
        seed: u64,
        max_iterations: usize,
        gradient_tolerance: f64,
        relative_tolerance: f64,
        signal_variance_bounds: (f64, f64),
        length_scale_bounds: (f64, f64),
        noise_variance_bounds: (f64, f64),
    ) -> PyResult<(Self, PyOptimiseReport)> {
        let x = arrays::matrix("x", "(n, d)", &x)?;
        let y = arrays::matrix("y", "(n, p)", &y)?;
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
        let regressor = GpRegressor::new(initial.inner.clone(), fit_options(standardise));
        let (inner, report) = py
            .detach(|| regressor.optimise(x.view(), y.view(), &options))
            .map_err(errors::gp)?;
        Ok((Self { inner }, PyOptimiseReport { inner: report }))
    }

    /// Posterior mean and latent (noise-free) standard deviation at the test points.
    ///
    /// ``x``: shape (m, d). Returns ``(mean, std)``, both shape (m, p), in target units.
    /// For the predictive spread of a new noisy observation add ``observation_noise``
    /// to ``std**2``.
    fn predict<'py>(&self, py: Python<'py>, x: ArrayIn<'py>) -> PyResult<(Out2<'py>, Out2<'py>)> {
        let x = arrays::matrix("x", "(m, d)", &x)?;
        let gp = &self.inner;
        let (mean, std) = py
            .detach(|| {
                gp.predict(x.view()).map(|p| {
                    let std = faer::Mat::from_fn(p.variance.nrows(), p.variance.ncols(), |i, j| {
                        p.variance[(i, j)].sqrt()
                    });
                    (p.mean, std)
                })
            })
            .map_err(errors::gp)?;
        Ok((
            arrays::from_mat(py, mean.as_ref()),
            arrays::from_mat(py, std.as_ref()),
        ))
    }

    /// Posterior mean only, shape (m, p), for test points ``x`` of shape (m, d).
    fn predict_mean<'py>(&self, py: Python<'py>, x: ArrayIn<'py>) -> PyResult<Out2<'py>> {
        let x = arrays::matrix("x", "(m, d)", &x)?;
        let gp = &self.inner;
        let p = py.detach(|| gp.predict(x.view())).map_err(errors::gp)?;
        Ok(arrays::from_mat(py, p.mean.as_ref()))
    }

    /// Posterior mean and full latent covariance of the test points.
    ///
    /// ``x``: shape (m, d). Returns ``(mean, cov)``: mean shape (m, p), cov shape
    /// (p, m, m) (output c's covariance between the m test points, target units^2).
    fn predict_cov<'py>(
        &self,
        py: Python<'py>,
        x: ArrayIn<'py>,
    ) -> PyResult<(Out2<'py>, Out3<'py>)> {
        let x = arrays::matrix("x", "(m, d)", &x)?;
        let gp = &self.inner;
        let (mean, cov, m) = py
            .detach(|| -> Result<_, tactile_gp::GpError> {
                let joint = gp.predict_joint(x.view())?;
                let m = joint.mean.nrows();
                let mut cov = Vec::with_capacity(joint.output_scale.len() * m * m);
                for c in 0..joint.output_scale.len() {
                    let cc = joint.covariance_of_output(c)?;
                    for i in 0..m {
                        for j in 0..m {
                            cov.push(cc[(i, j)]);
                        }
                    }
                }
                Ok((joint.mean, cov, m))
            })
            .map_err(errors::gp)?;
        let p = mean.ncols();
        let cov = numpy::ndarray::Array3::from_shape_vec((p, m, m), cov)
            .map_err(|e| PyValueError::new_err(format!("internal shape error: {e}")))?;
        Ok((
            arrays::from_mat(py, mean.as_ref()),
            numpy::IntoPyArray::into_pyarray(cov, py),
        ))
    }

    /// ``ln p(Y | X, theta)`` of the (standardised) targets, summed over the outputs.
    fn log_marginal_likelihood(&self) -> f64 {
        self.inner.log_marginal_likelihood()
    }

    /// ``(value, gradient)``: the log marginal likelihood and its analytic gradient with
    /// respect to ``theta = [ln sigma_f^2, ln l_1, ..., ln l_m, ln sigma_n^2]``, shape (m + 2,).
    fn log_marginal_likelihood_gradient<'py>(&self, py: Python<'py>) -> (f64, Out1<'py>) {
        let gp = &self.inner;
        let lml = py.detach(|| gp.log_marginal_likelihood_with_gradient());
        (lml.value, arrays::from_vec(py, lml.gradient))
    }

    /// Number of training samples n.
    #[getter]
    fn n_samples(&self) -> usize {
        self.inner.n_samples()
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

    /// The hyperparameters of the posterior.
    #[getter]
    fn hyperparameters(&self) -> PyHyperparameters {
        PyHyperparameters {
            inner: self.inner.hyperparameters().clone(),
        }
    }

    /// Jitter added to the kernel diagonal (besides sigma_n^2) to factorise it; 0 if none.
    #[getter]
    fn jitter(&self) -> f64 {
        self.inner.jitter()
    }

    /// Observation-noise variance per output in target units^2, shape (p,).
    #[getter]
    fn observation_noise<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.observation_noise())
    }

    /// Per-output offset of the target standardisation, shape (p,) (0 without it).
    #[getter]
    fn output_offset<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.output_scaling().offset().to_vec())
    }

    /// Per-output scale of the target standardisation, shape (p,) (1 without it).
    #[getter]
    fn output_scale<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.output_scaling().scale().to_vec())
    }

    /// Lower Cholesky factor L of ``K + (sigma_n^2 + jitter) I``, shape (n, n).
    #[getter]
    fn cholesky_factor<'py>(&self, py: Python<'py>) -> Out2<'py> {
        // tactile-gp hands out faer's factor storage, whose strict upper triangle still
        // holds the kernel matrix; only the lower triangle is L.
        let l = self.inner.cholesky_factor();
        let n = l.nrows();
        let lower = faer::Mat::from_fn(n, n, |i, j| if j <= i { l[(i, j)] } else { 0.0 });
        arrays::from_mat(py, lower.as_ref())
    }

    /// ``alpha = (K + sigma^2 I)^-1 Y`` in standardised units, shape (n, p).
    #[getter]
    fn alpha<'py>(&self, py: Python<'py>) -> Out2<'py> {
        arrays::from_mat(py, self.inner.alpha())
    }

    fn __repr__(&self) -> String {
        format!(
            "GaussianProcess(n_samples={}, input_dim={}, outputs={}, kernel={:?})",
            self.inner.n_samples(),
            self.inner.input_dim(),
            self.inner.outputs(),
            kernel_name(self.inner.hyperparameters().kernel)
        )
    }
}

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
