use faer::MatRef;

use crate::core::{Core, PredictWorkspace, Rows, check_finite_slice, check_len};
use crate::error::GpError;
use crate::fitted::{FitOptions, FittedGp, GpRegressor};
use crate::kernel::Hyperparameters;
use crate::optimise::{OptimiseOptions, OptimiseReport};
use crate::scaling::{OutputScaling, TargetScaling};

/// Handle of a sample pushed into an [`OnlineGp`]; handles increase by one per push and
/// are never reused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SampleId(u64);

impl SampleId {
    /// The handle as a number (0 for the first sample ever pushed).
    pub fn get(self) -> u64 {
        self.0
    }
}

/// A GP posterior over a sliding window of the most recent samples, updated in O(n²) per
/// change instead of refactorised in O(n³).
///
/// * [`OnlineGp::push`] extends the Cholesky factor by one row (evicting the oldest
///   sample first when the window is full);
/// * [`OnlineGp::pop_oldest`] removes the oldest sample by a rank-one update of the
///   trailing factor;
/// * [`OnlineGp::replace_target`] changes one target (a late true sample replacing a
///   provisional prediction) without touching the factor.
///
/// Each leaves the same posterior as a batch fit on the window (up to rounding), with the
/// hyperparameters, jitter and output scaling held fixed; [`OnlineGp::set_hyperparameters`]
/// and [`OnlineGp::refit_hyperparameters`] refactorise (and, with
/// [`TargetScaling::Standardise`], recompute the output scaling from the window).
#[derive(Debug, Clone)]
pub struct OnlineGp {
    core: Core,
    x_raw: Rows,
    y_raw: Rows,
    first_id: u64,
    capacity: usize,
    options: FitOptions,
}

impl OnlineGp {
    /// An empty window for up to `capacity` samples of `input_dim` inputs and `outputs`
    /// targets. With [`TargetScaling::Standardise`] the scaling is the identity until the
    /// first [`OnlineGp::set_hyperparameters`] or [`OnlineGp::refit_hyperparameters`].
    ///
    /// # Errors
    /// [`GpError::InvalidOption`] for a zero capacity or output count,
    /// [`GpError::InvalidHyperparameter`], [`GpError::DimensionMismatch`] for a fixed
    /// scaling of the wrong width.
    pub fn new(
        hyperparameters: Hyperparameters,
        input_dim: usize,
        outputs: usize,
        capacity: usize,
        options: FitOptions,
    ) -> Result<Self, GpError> {
        if capacity == 0 {
            return Err(GpError::InvalidOption {
                name: "window capacity",
                reason: "must be at least 1",
            });
        }
        if outputs == 0 {
            return Err(GpError::InvalidOption {
                name: "outputs",
                reason: "must be at least 1",
            });
        }
        options.jitter.check()?;
        let hyper = hyperparameters.check(input_dim)?;
        let scaling = match &options.target_scaling {
            TargetScaling::Fixed(s) => {
                check_len("output-scaling columns", outputs, s.outputs())?;
                s.clone()
            }
            _ => OutputScaling::identity(outputs),
        };
        Ok(Self {
            core: Core::empty(hyper, scaling, options.jitter, capacity, true),
            x_raw: Rows::with_capacity(input_dim, capacity),
            y_raw: Rows::with_capacity(outputs, capacity),
            first_id: 0,
            capacity,
            options,
        })
    }

    /// A window filled with the rows of `x` (n × d) and `y` (n × p), oldest first, and
    /// factorised in one go (output scaling resolved from `y`). Keeps the last `capacity`
    /// rows if there are more.
    ///
    /// # Errors
    /// As [`OnlineGp::new`] and [`GpRegressor::fit`].
    pub fn from_samples(
        hyperparameters: Hyperparameters,
        x: MatRef<'_, f64>,
        y: MatRef<'_, f64>,
        capacity: usize,
        options: FitOptions,
    ) -> Result<Self, GpError> {
        crate::fitted::check_training_data(x, y)?;
        let mut gp = Self::new(hyperparameters, x.ncols(), y.ncols(), capacity, options)?;
        let skip = x.nrows().saturating_sub(capacity);
        let mut xr = vec![0.0; x.ncols()];
        let mut yr = vec![0.0; y.ncols()];
        for i in skip..x.nrows() {
            for (j, v) in xr.iter_mut().enumerate() {
                *v = x[(i, j)];
            }
            for (j, v) in yr.iter_mut().enumerate() {
                *v = y[(i, j)];
            }
            gp.x_raw.push(&xr);
            gp.y_raw.push(&yr);
        }
        gp.first_id = skip as u64;
        let h = gp.core.hyper.raw().clone();
        gp.set_hyperparameters(h)?;
        Ok(gp)
    }

    /// Samples in the window.
    pub fn len(&self) -> usize {
        self.core.n()
    }

    /// Whether the window is empty (predictions are then the prior).
    pub fn is_empty(&self) -> bool {
        self.core.n() == 0
    }

    /// Largest number of samples the window holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Input dimension d.
    pub fn input_dim(&self) -> usize {
        self.core.d
    }

    /// Output count p.
    pub fn outputs(&self) -> usize {
        self.core.p
    }

    /// Handle of the oldest sample in the window (if any).
    pub fn oldest(&self) -> Option<SampleId> {
        (!self.is_empty()).then_some(SampleId(self.first_id))
    }

    /// Handle of the most recently pushed sample still in the window (if any).
    pub fn newest(&self) -> Option<SampleId> {
        (!self.is_empty()).then(|| SampleId(self.first_id + self.len() as u64 - 1))
    }

    /// Handle the next pushed sample will get.
    pub fn next_id(&self) -> SampleId {
        SampleId(self.first_id + self.len() as u64)
    }

    /// The current hyperparameters.
    pub fn hyperparameters(&self) -> &Hyperparameters {
        self.core.hyper.raw()
    }

    /// The output scaling currently in force.
    pub fn output_scaling(&self) -> &OutputScaling {
        &self.core.scaling
    }

    /// Jitter currently added to the diagonal besides `σ_n²` (0 when none was needed).
    pub fn jitter(&self) -> f64 {
        self.core.jitter
    }

    /// Observation-noise variance per output in target units (`σ_n² · scale²`).
    pub fn observation_noise(&self) -> Vec<f64> {
        let s2 = self.core.hyper.noise_variance();
        self.core
            .scaling
            .scale()
            .iter()
            .map(|s| s2 * s * s)
            .collect()
    }

    /// Raw inputs of the window, n × d, oldest first.
    pub fn inputs(&self) -> MatRef<'_, f64> {
        MatRef::from_row_major_slice(self.x_raw.as_slice(), self.x_raw.len(), self.core.d)
    }

    /// Raw targets of the window, n × p, oldest first.
    pub fn targets(&self) -> MatRef<'_, f64> {
        MatRef::from_row_major_slice(self.y_raw.as_slice(), self.y_raw.len(), self.core.p)
    }

    /// The lower Cholesky factor of the window's `K + (σ_n² + jitter) I`.
    pub fn cholesky_factor(&self) -> MatRef<'_, f64> {
        self.core.l_ref()
    }

    /// `α = (K + σ²I)⁻¹ Y` (standardised targets), n × p; recomputed (two O(n²p)
    /// triangular solves' worth) only if the window changed since the last call.
    pub fn alpha(&mut self) -> MatRef<'_, f64> {
        self.core.refresh_alpha();
        self.core.alpha_ref()
    }

    /// A workspace sized for this window's capacity.
    pub fn workspace(&self) -> PredictWorkspace {
        PredictWorkspace::with_capacity(self.capacity, self.core.d)
    }

    fn check_sample(&self, x: &[f64], y: &[f64]) -> Result<(), GpError> {
        check_len("sample input length", self.core.d, x.len())?;
        check_len("sample target length", self.core.p, y.len())?;
        check_finite_slice("sample input", 0, x)?;
        check_finite_slice("sample target", 0, y)
    }

    fn standardise_into(&self, y: &[f64], out: &mut [f64]) {
        let s = &self.core.scaling;
        for ((o, &v), (&off, &sc)) in out.iter_mut().zip(y).zip(s.offset().iter().zip(s.scale())) {
            *o = (v - off) / sc;
        }
    }

    /// Appends a sample (input `x`, length d; target `y`, length p), evicting the oldest
    /// when the window is full. O(n² + nd + np); refactorises with escalated jitter only if
    /// the new pivot is not positive.
    ///
    /// # Errors
    /// [`GpError::DimensionMismatch`], [`GpError::NonFinite`], and
    /// [`GpError::NotPositiveDefinite`] when even the largest jitter fails (the sample is
    /// then not added, though an eviction made room for it stays done).
    pub fn push(&mut self, x: &[f64], y: &[f64]) -> Result<SampleId, GpError> {
        self.check_sample(x, y)?;
        if self.len() == self.capacity {
            self.pop_oldest()?;
        }
        let d = self.core.d;
        let p = self.core.p;
        let mut xs = [0.0f64; 128];
        let mut ys = [0.0f64; 32];
        let mut xs_heap;
        let mut ys_heap;
        let xs: &mut [f64] = if d <= xs.len() {
            &mut xs[..d]
        } else {
            xs_heap = vec![0.0; d];
            &mut xs_heap
        };
        let ys: &mut [f64] = if p <= ys.len() {
            &mut ys[..p]
        } else {
            ys_heap = vec![0.0; p];
            &mut ys_heap
        };
        self.core.hyper.scale_into(x, xs);
        self.standardise_into(y, ys);
        self.core.push(xs, ys)?;
        self.x_raw.push(x);
        self.y_raw.push(y);
        Ok(SampleId(self.first_id + self.len() as u64 - 1))
    }

    /// Removes the oldest sample and returns its handle. O(n² + np).
    ///
    /// # Errors
    /// [`GpError::EmptyTrainingSet`] when the window is empty.
    pub fn pop_oldest(&mut self) -> Result<SampleId, GpError> {
        if self.is_empty() {
            return Err(GpError::EmptyTrainingSet);
        }
        self.core.pop_front();
        self.x_raw.pop_front();
        self.y_raw.pop_front();
        let id = SampleId(self.first_id);
        self.first_id += 1;
        Ok(id)
    }

    /// Replaces the target of sample `id` by `y` (length p) without refactorising:
    /// `Z` changes by `(L⁻¹eᵢ)δᵀ`, O((n−i)² + (n−i)p) for window position i.
    ///
    /// # Errors
    /// [`GpError::UnknownSample`] when `id` is not in the window,
    /// [`GpError::DimensionMismatch`], [`GpError::NonFinite`].
    pub fn replace_target(&mut self, id: SampleId, y: &[f64]) -> Result<(), GpError> {
        check_len("sample target length", self.core.p, y.len())?;
        check_finite_slice("sample target", 0, y)?;
        let next = self.first_id + self.len() as u64;
        if id.0 < self.first_id || id.0 >= next {
            return Err(GpError::UnknownSample {
                id: id.0,
                oldest: self.first_id,
                next,
            });
        }
        let i = (id.0 - self.first_id) as usize;
        let p = self.core.p;
        let mut ys = [0.0f64; 32];
        let mut ys_heap;
        let ys: &mut [f64] = if p <= ys.len() {
            &mut ys[..p]
        } else {
            ys_heap = vec![0.0; p];
            &mut ys_heap
        };
        self.standardise_into(y, ys);
        self.core.replace_target(i, ys);
        self.y_raw.row_mut(i).copy_from_slice(y);
        Ok(())
    }

    /// Posterior mean and latent variance (p values each) at `x`, as
    /// [`FittedGp::predict_one_into`]; on an empty window, the prior. Does not allocate
    /// once `ws` is large enough (see [`OnlineGp::workspace`]).
    ///
    /// # Errors
    /// [`GpError::DimensionMismatch`], [`GpError::NonFinite`].
    pub fn predict_one_into(
        &self,
        x: &[f64],
        ws: &mut PredictWorkspace,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), GpError> {
        self.core.predict_one(x, ws, mean, Some(variance))
    }

    /// Posterior mean only at `x`; refreshes `α` first if the window changed, after which
    /// each call is O(nd + np).
    ///
    /// # Errors
    /// [`GpError::DimensionMismatch`], [`GpError::NonFinite`].
    pub fn predict_mean_one_into(
        &mut self,
        x: &[f64],
        ws: &mut PredictWorkspace,
        mean: &mut [f64],
    ) -> Result<(), GpError> {
        self.core.refresh_alpha();
        self.core.predict_one(x, ws, mean, None)
    }

    /// Log marginal likelihood of the window's standardised targets. O(n p).
    pub fn log_marginal_likelihood(&self) -> f64 {
        self.core.log_marginal_likelihood()
    }

    /// Replaces the hyperparameters and refactorises the window from scratch (O(n³)),
    /// recomputing the output scaling from the window under [`TargetScaling::Standardise`].
    ///
    /// # Errors
    /// [`GpError::InvalidHyperparameter`], [`GpError::NotPositiveDefinite`]; the window is
    /// unchanged on error.
    pub fn set_hyperparameters(&mut self, hyperparameters: Hyperparameters) -> Result<(), GpError> {
        let hyper = hyperparameters.check(self.core.d)?;
        let scaling = match &self.options.target_scaling {
            TargetScaling::Standardise if self.x_raw.len() > 0 => {
                TargetScaling::Standardise.resolve(self.targets())?
            }
            _ => self.core.scaling.clone(),
        };
        let mut core = Core::empty(hyper, scaling, self.options.jitter, self.capacity, true);
        let (d, p) = (self.core.d, self.core.p);
        let mut xs = vec![0.0; d];
        let mut ys = vec![0.0; p];
        for i in 0..self.x_raw.len() {
            core.hyper.scale_into(self.x_raw.row(i), &mut xs);
            let y = self.y_raw.row(i);
            let s = &core.scaling;
            for c in 0..p {
                ys[c] = (y[c] - s.offset()[c]) / s.scale()[c];
            }
            core.xs.push(&xs);
            core.ys.push(&ys);
        }
        core.refactor(0.0)?;
        self.core = core;
        Ok(())
    }

    /// Fits the hyperparameters to the window by maximising the marginal likelihood
    /// (starting from the current values, see [`GpRegressor::optimise`]) and
    /// refactorises with the result.
    ///
    /// # Errors
    /// [`GpError::EmptyTrainingSet`] on an empty window, and as [`GpRegressor::optimise`].
    pub fn refit_hyperparameters(
        &mut self,
        options: &OptimiseOptions,
    ) -> Result<OptimiseReport, GpError> {
        if self.is_empty() {
            return Err(GpError::EmptyTrainingSet);
        }
        let fit_options = FitOptions {
            target_scaling: match &self.options.target_scaling {
                TargetScaling::Standardise => TargetScaling::Standardise,
                _ => TargetScaling::Fixed(self.core.scaling.clone()),
            },
            jitter: self.options.jitter,
        };
        let regressor = GpRegressor::new(self.core.hyper.raw().clone(), fit_options);
        let (fitted, report) = regressor.optimise(self.inputs(), self.targets(), options)?;
        self.set_hyperparameters(fitted.hyperparameters().clone())?;
        Ok(report)
    }

    /// A batch fit on the current window with the current hyperparameters, jitter policy
    /// and output scaling (what every update is equivalent to).
    ///
    /// # Errors
    /// [`GpError::EmptyTrainingSet`] on an empty window, [`GpError::NotPositiveDefinite`].
    pub fn to_fitted(&self) -> Result<FittedGp, GpError> {
        let options = FitOptions {
            target_scaling: TargetScaling::Fixed(self.core.scaling.clone()),
            jitter: self.options.jitter,
        };
        GpRegressor::new(self.core.hyper.raw().clone(), options).fit(self.inputs(), self.targets())
    }
}
