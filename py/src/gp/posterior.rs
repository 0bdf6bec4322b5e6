//! The batch posterior and the marginal-likelihood optimiser.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use tactile_gp::{FittedGp, GpRegressor, HyperparameterBounds, OptimiseOptions, OptimiseReport};

use super::{PyHyperparameters, fit_options, kernel_name};
use crate::arrays::{self, ArrayIn, Out1, Out2, Out3};
use crate::errors;
/// What the marginal-likelihood optimisation did at each start.
#[pyclass(module = "tactile._core", name = "OptimiseReport", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyOptimiseReport {
    pub(super) inner: OptimiseReport,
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
pub(super) fn optimise_options(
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
