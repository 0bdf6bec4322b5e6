use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::core::{Core, JitterPolicy, PredictWorkspace, check_finite, check_len};
use crate::error::GpError;
use crate::kernel::{CheckedHyperparameters, Hyperparameters, squared_distance};
use crate::scaling::{OutputScaling, TargetScaling};

/// Options shared by batch fits and online windows.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct FitOptions {
    /// How targets are standardised before fitting.
    pub target_scaling: TargetScaling,
    /// Jitter escalation on a non-positive-definite kernel matrix.
    pub jitter: JitterPolicy,
}

impl FitOptions {
    /// Options with scikit-learn's `normalize_y=True` behaviour.
    pub fn standardised() -> Self {
        Self {
            target_scaling: TargetScaling::Standardise,
            ..Self::default()
        }
    }
}

/// A Gaussian-process regressor: hyperparameters plus fit options, not yet bound to data.
#[derive(Debug, Clone, PartialEq)]
pub struct GpRegressor {
    hyperparameters: Hyperparameters,
    options: FitOptions,
}

/// Validates `x` (n × d) and `y` (n × p).
pub(crate) fn check_training_data(x: MatRef<'_, f64>, y: MatRef<'_, f64>) -> Result<(), GpError> {
    if x.nrows() == 0 {
        return Err(GpError::EmptyTrainingSet);
    }
    check_len("target rows (must equal input rows)", x.nrows(), y.nrows())?;
    if y.ncols() == 0 {
        return Err(GpError::DimensionMismatch {
            what: "target columns (at least one output)",
            expected: 1,
            actual: 0,
        });
    }
    check_finite("training inputs", x)?;
    check_finite("training targets", y)?;
    Ok(())
}

impl GpRegressor {
    /// A regressor with the given (not yet checked) hyperparameters and options.
    pub fn new(hyperparameters: Hyperparameters, options: FitOptions) -> Self {
        Self {
            hyperparameters,
            options,
        }
    }

    /// The hyperparameters fits start from.
    pub fn hyperparameters(&self) -> &Hyperparameters {
        &self.hyperparameters
    }

    /// The fit options.
    pub fn options(&self) -> &FitOptions {
        &self.options
    }

    /// Fits the posterior for fixed hyperparameters: kernel matrix, Cholesky factor with
    /// jitter escalation, `Z = L⁻¹Y` and `α = L⁻ᵀZ`. O(n²d + n³/3 + n²p).
    ///
    /// `x` is n × d (one sample per row), `y` is n × p (one output per column).
    ///
    /// # Errors
    /// [`GpError::EmptyTrainingSet`], [`GpError::DimensionMismatch`],
    /// [`GpError::NonFinite`] (naming row and column), [`GpError::InvalidHyperparameter`],
    /// [`GpError::NotPositiveDefinite`].
    pub fn fit(&self, x: MatRef<'_, f64>, y: MatRef<'_, f64>) -> Result<FittedGp, GpError> {
        check_training_data(x, y)?;
        let hyper = self.hyperparameters.check(x.ncols())?;
        let scaling = self.options.target_scaling.resolve(y)?;
        fit_checked(hyper, scaling, self.options.jitter, x, y)
    }
}

pub(crate) fn fit_checked(
    hyper: CheckedHyperparameters,
    scaling: OutputScaling,
    jitter: JitterPolicy,
    x: MatRef<'_, f64>,
    y: MatRef<'_, f64>,
) -> Result<FittedGp, GpError> {
    Ok(FittedGp {
        core: Core::fit(hyper, scaling, jitter, x, y)?,
    })
}

/// Batch prediction: means and per-point latent variances, both m × p in target units.
#[derive(Debug, Clone)]
pub struct Prediction {
    /// Posterior means, m × p.
    pub mean: Mat<f64>,
    /// Posterior latent variances `σ_f² − k*ᵀ(K+σ²I)⁻¹k*`, scaled per output, m × p.
    pub variance: Mat<f64>,
}

/// Batch prediction with the full latent covariance of the test points.
#[derive(Debug, Clone)]
pub struct JointPrediction {
    /// Posterior means, m × p.
    pub mean: Mat<f64>,
    /// `K** − K*ᵀ(K+σ²I)⁻¹K*`, m × m, in standardised units; output `c`'s covariance is
    /// this times `output_scale[c]²` (see [`JointPrediction::covariance_of_output`]).
    pub covariance: Mat<f64>,
    /// Per-output scale of the targets.
    pub output_scale: Vec<f64>,
}

impl JointPrediction {
    /// The m × m covariance of output `c` in target units.
    ///
    /// # Errors
    /// [`GpError::DimensionMismatch`] when `c` is not an output index.
    pub fn covariance_of_output(&self, c: usize) -> Result<Mat<f64>, GpError> {
        let s = *self.output_scale.get(c).ok_or(GpError::DimensionMismatch {
            what: "output index (must be below the output count)",
            expected: self.output_scale.len(),
            actual: c,
        })?;
        let m = self.covariance.nrows();
        Ok(Mat::from_fn(m, m, |i, j| self.covariance[(i, j)] * s * s))
    }
}

/// A GP posterior for fixed hyperparameters over a fixed training set.
#[derive(Debug, Clone)]
pub struct FittedGp {
    pub(crate) core: Core,
}

impl FittedGp {
    /// Number of training samples n.
    pub fn n_samples(&self) -> usize {
        self.core.n()
    }

    /// Input dimension d.
    pub fn input_dim(&self) -> usize {
        self.core.d
    }

    /// Output count p.
    pub fn outputs(&self) -> usize {
        self.core.p
    }

    /// The hyperparameters (serialisable: save these to rebuild the model).
    pub fn hyperparameters(&self) -> &Hyperparameters {
        self.core.hyper.raw()
    }

    /// The map between target units and the standardised units the GP works in.
    pub fn output_scaling(&self) -> &OutputScaling {
        &self.core.scaling
    }

    /// Jitter added to the diagonal (besides `σ_n²`) to make the factorisation succeed;
    /// 0 when none was needed.
    pub fn jitter(&self) -> f64 {
        self.core.jitter
    }

    /// Observation-noise variance per output in target units (`σ_n² · scale²`); add it to
    /// a latent variance for the predictive variance of a new noisy observation.
    pub fn observation_noise(&self) -> Vec<f64> {
        let s2 = self.core.hyper.noise_variance();
        self.core
            .scaling
            .scale()
            .iter()
            .map(|s| s2 * s * s)
            .collect()
    }

    /// The lower Cholesky factor `L` of `K + (σ_n² + jitter) I`, n × n.
    pub fn cholesky_factor(&self) -> MatRef<'_, f64> {
        self.core.l_ref()
    }

    /// `α = (K + σ²I)⁻¹ Y` (standardised targets), n × p.
    pub fn alpha(&self) -> MatRef<'_, f64> {
        self.core.alpha_ref()
    }

    /// A workspace sized for this model.
    pub fn workspace(&self) -> PredictWorkspace {
        PredictWorkspace::with_capacity(self.core.n(), self.core.d)
    }

    /// Posterior mean (`p` values) and latent variance (`p` values, one per output since
    /// standardisation scales it per output) at one test point `x` (length d).
    /// Does not allocate once `ws` is large enough (see [`FittedGp::workspace`]).
    ///
    /// # Errors
    /// [`GpError::DimensionMismatch`] for wrong slice lengths, [`GpError::NonFinite`] for a
    /// non-finite `x`.
    pub fn predict_one_into(
        &self,
        x: &[f64],
        ws: &mut PredictWorkspace,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), GpError> {
        self.core.predict_one(x, ws, mean, Some(variance))
    }

    /// Posterior mean only at one test point: O(nd + np), no triangular solve.
    ///
    /// # Errors
    /// As [`FittedGp::predict_one_into`].
    pub fn predict_mean_one_into(
        &self,
        x: &[f64],
        ws: &mut PredictWorkspace,
        mean: &mut [f64],
    ) -> Result<(), GpError> {
        self.core.predict_one(x, ws, mean, None)
    }

    /// Cross-covariance `K(X, X*)` (n × m) for validated test points.
    fn cross_kernel(&self, x: MatRef<'_, f64>) -> Mat<f64> {
        let core = &self.core;
        let (n, d, m) = (core.n(), core.d, x.nrows());
        let mut scaled = vec![0.0; m * d];
        let mut row = vec![0.0; d];
        for t in 0..m {
            for (j, r) in row.iter_mut().enumerate() {
                *r = x[(t, j)];
            }
            core.hyper.scale_into(&row, &mut scaled[t * d..(t + 1) * d]);
        }
        let sf2 = core.signal_variance();
        let kern = core.hyper.kernel();
        let xs = core.xs.as_slice();
        Mat::from_fn(n, m, |i, t| {
            sf2 * kern.correlation(squared_distance(
                &xs[i * d..(i + 1) * d],
                &scaled[t * d..(t + 1) * d],
            ))
        })
    }

    fn check_test_points(&self, x: MatRef<'_, f64>) -> Result<(), GpError> {
        check_len("test input columns", self.core.d, x.ncols())?;
        check_finite("test inputs", x)
    }

    /// `V = L⁻¹ K(X, X*)` (n × m) and the means (m × p, target units).
    fn solve_batch(&self, x: MatRef<'_, f64>) -> (Mat<f64>, Mat<f64>) {
        let core = &self.core;
        let mut v = self.cross_kernel(x);
        let mean_std = v.transpose() * core.alpha_ref();
        let (off, sc) = (core.scaling.offset(), core.scaling.scale());
        let mean = Mat::from_fn(x.nrows(), core.p, |t, c| off[c] + sc[c] * mean_std[(t, c)]);
        if core.n() > 0 {
            faer::linalg::triangular_solve::solve_lower_triangular_in_place(
                core.l_ref(),
                v.as_mut(),
                faer::Par::Seq,
            );
        }
        (v, mean)
    }

    /// Means and latent variances for a batch of test points `x` (m × d).
    ///
    /// # Errors
    /// [`GpError::DimensionMismatch`], [`GpError::NonFinite`].
    pub fn predict(&self, x: MatRef<'_, f64>) -> Result<Prediction, GpError> {
        self.check_test_points(x)?;
        let (v, mean) = self.solve_batch(x);
        let sf2 = self.core.signal_variance();
        let sc = self.core.scaling.scale();
        let latent: Vec<f64> = (0..x.nrows())
            .map(|t| {
                let col = v.col(t);
                (sf2 - col.iter().map(|a| a * a).sum::<f64>()).max(0.0)
            })
            .collect();
        let variance = Mat::from_fn(x.nrows(), self.core.p, |t, c| latent[t] * sc[c] * sc[c]);
        Ok(Prediction { mean, variance })
    }

    /// Means and the full latent covariance for a batch of test points `x` (m × d).
    ///
    /// # Errors
    /// [`GpError::DimensionMismatch`], [`GpError::NonFinite`].
    pub fn predict_joint(&self, x: MatRef<'_, f64>) -> Result<JointPrediction, GpError> {
        self.check_test_points(x)?;
        let (v, mean) = self.solve_batch(x);
        let core = &self.core;
        let m = x.nrows();
        let d = core.d;
        let mut scaled = vec![0.0; m * d];
        let mut row = vec![0.0; d];
        for t in 0..m {
            for (j, r) in row.iter_mut().enumerate() {
                *r = x[(t, j)];
            }
            core.hyper.scale_into(&row, &mut scaled[t * d..(t + 1) * d]);
        }
        let sf2 = core.signal_variance();
        let kern = core.hyper.kernel();
        let vtv = v.transpose() * &v;
        let covariance = Mat::from_fn(m, m, |a, b| {
            let kab = sf2
                * kern.correlation(squared_distance(
                    &scaled[a * d..(a + 1) * d],
                    &scaled[b * d..(b + 1) * d],
                ));
            let c = kab - vtv[(a, b)];
            if a == b { c.max(0.0) } else { c }
        });
        Ok(JointPrediction {
            mean,
            covariance,
            output_scale: core.scaling.scale().to_vec(),
        })
    }

    /// `ln p(Y | X, θ)` of the standardised targets (summed over outputs), as
    /// scikit-learn's `log_marginal_likelihood_value_`.
    pub fn log_marginal_likelihood(&self) -> f64 {
        self.core.log_marginal_likelihood()
    }
}
