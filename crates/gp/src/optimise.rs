//! Marginal-likelihood maximisation in log-hyperparameter space.
//!
//! The optimiser is a projected L-BFGS written here. Neither maintained candidate fits:
//! `lbfgsb` 0.1.1 wraps the L-BFGS-B C code (needs a C toolchain plus bindgen/libclang at
//! build time, and exposes `anyhow` errors), and `argmin` 0.11's L-BFGS has no box
//! constraints (only an L1 penalty); its bounded solvers are derivative-free.

use std::collections::VecDeque;

use faer::MatRef;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::GpError;
use crate::fitted::{FittedGp, GpRegressor, check_training_data, fit_checked};
use crate::kernel::Hyperparameters;

/// Box bounds, in natural units, for each hyperparameter group; the optimiser works on
/// their logarithms. A group with `lower == upper` is held fixed at that value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct HyperparameterBounds {
    /// `(lower, upper)` for `σ_f²`.
    pub signal_variance: (f64, f64),
    /// `(lower, upper)` for every length scale.
    pub length_scale: (f64, f64),
    /// `(lower, upper)` for `σ_n²`.
    pub noise_variance: (f64, f64),
}

impl Default for HyperparameterBounds {
    /// scikit-learn's defaults for `ConstantKernel` and `RBF`/`Matern` (1e-5, 1e5); the
    /// noise floor is 1e-8 so that the kernel matrix stays reasonably conditioned.
    fn default() -> Self {
        Self {
            signal_variance: (1e-5, 1e5),
            length_scale: (1e-5, 1e5),
            noise_variance: (1e-8, 1e5),
        }
    }
}

/// Options for [`GpRegressor::optimise`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct OptimiseOptions {
    /// Box bounds.
    pub bounds: HyperparameterBounds,
    /// Extra starts drawn uniformly in the log box after the initial hyperparameters.
    pub restarts: usize,
    /// Seed of the ChaCha8 stream the extra starts are drawn from.
    pub seed: u64,
    /// Iteration limit per start.
    pub max_iterations: usize,
    /// Stop when the largest projected-gradient component is below this.
    pub gradient_tolerance: f64,
    /// Stop when an iteration improves `−ln p` by less than this, relatively.
    pub relative_tolerance: f64,
    /// Number of L-BFGS correction pairs kept.
    pub memory: usize,
}

impl Default for OptimiseOptions {
    fn default() -> Self {
        Self {
            bounds: HyperparameterBounds::default(),
            restarts: 2,
            seed: 0,
            max_iterations: 200,
            gradient_tolerance: 1e-5,
            relative_tolerance: 1e-10,
            memory: 10,
        }
    }
}

/// What one start of the optimisation did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartOutcome {
    /// Initial log hyperparameters (after clamping to the bounds).
    pub initial: Vec<f64>,
    /// Final log hyperparameters.
    pub theta: Vec<f64>,
    /// `ln p(Y | X, θ)` at `theta` (−∞ when the start was never finite).
    pub log_marginal_likelihood: f64,
    /// Iterations taken.
    pub iterations: usize,
    /// Likelihood evaluations.
    pub evaluations: usize,
    /// Whether a tolerance (rather than the iteration limit or a failed line search)
    /// stopped it.
    pub converged: bool,
}

/// The result of every start and which one won.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimiseReport {
    /// One entry per start, the initial hyperparameters first.
    pub starts: Vec<StartOutcome>,
    /// Index into `starts` of the highest likelihood.
    pub best: usize,
}

fn log_bounds(b: (f64, f64), name: &'static str) -> Result<(f64, f64), GpError> {
    if !(b.0.is_finite() && b.1.is_finite() && b.0 > 0.0 && b.0 <= b.1) {
        return Err(GpError::InvalidOption {
            name,
            reason: "bounds must be finite with 0 < lower <= upper",
        });
    }
    Ok((b.0.ln(), b.1.ln()))
}

impl OptimiseOptions {
    fn log_box(&self, n_lengths: usize) -> Result<(Vec<f64>, Vec<f64>), GpError> {
        let s = log_bounds(self.bounds.signal_variance, "signal-variance bounds")?;
        let l = log_bounds(self.bounds.length_scale, "length-scale bounds")?;
        let n = log_bounds(self.bounds.noise_variance, "noise-variance bounds")?;
        if self.memory == 0 {
            return Err(GpError::InvalidOption {
                name: "memory",
                reason: "must be at least 1",
            });
        }
        if !(self.gradient_tolerance >= 0.0 && self.relative_tolerance >= 0.0) {
            return Err(GpError::InvalidOption {
                name: "tolerances",
                reason: "must be >= 0",
            });
        }
        let mut lo = vec![s.0];
        let mut hi = vec![s.1];
        lo.extend(std::iter::repeat_n(l.0, n_lengths));
        hi.extend(std::iter::repeat_n(l.1, n_lengths));
        lo.push(n.0);
        hi.push(n.1);
        Ok((lo, hi))
    }
}

impl GpRegressor {
    /// Maximises the log marginal likelihood over the log hyperparameters within the
    /// bounds, from the regressor's hyperparameters and `options.restarts` further
    /// starts (deterministic for a given seed), and fits the best.
    ///
    /// The output scaling is resolved once from `y`, so every start sees the same
    /// standardised targets. The kernel family and the length-scale count (isotropic or
    /// ARD) are kept.
    ///
    /// # Errors
    /// As [`GpRegressor::fit`]; [`GpError::InvalidOption`] for bad bounds or options;
    /// [`GpError::OptimisationFailed`] when no start has a finite likelihood.
    pub fn optimise(
        &self,
        x: MatRef<'_, f64>,
        y: MatRef<'_, f64>,
        options: &OptimiseOptions,
    ) -> Result<(FittedGp, OptimiseReport), GpError> {
        check_training_data(x, y)?;
        let start = self.hyperparameters().check(x.ncols())?;
        let kernel = start.kernel();
        let scaling = self.options().target_scaling.resolve(y)?;
        let jitter = self.options().jitter;
        jitter.check()?;
        let (lo, hi) = options.log_box(start.n_log_parameters() - 2)?;
        let objective = |theta: &[f64]| -> Option<(f64, Vec<f64>)> {
            let h = Hyperparameters::from_log_vector(kernel, theta)
                .ok()?
                .check(x.ncols())
                .ok()?;
            let gp = fit_checked(h, scaling.clone(), jitter, x, y).ok()?;
            let lml = gp.log_marginal_likelihood_with_gradient();
            let g: Vec<f64> = lml.gradient.iter().map(|g| -g).collect();
            (lml.value.is_finite() && g.iter().all(|v| v.is_finite())).then_some((-lml.value, g))
        };
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        let mut initials = vec![start.raw().to_log_vector()];
        for _ in 0..options.restarts {
            initials.push(
                lo.iter()
                    .zip(&hi)
                    .map(|(&a, &b)| if a < b { rng.random_range(a..b) } else { a })
                    .collect(),
            );
        }
        let starts: Vec<StartOutcome> = initials
            .into_iter()
            .map(|x0| minimise(&objective, x0, &lo, &hi, options))
            .collect();
        let best = starts
            .iter()
            .enumerate()
            .filter(|(_, s)| s.log_marginal_likelihood.is_finite())
            .max_by(|a, b| {
                a.1.log_marginal_likelihood
                    .total_cmp(&b.1.log_marginal_likelihood)
            })
            .map(|(i, _)| i)
            .ok_or(GpError::OptimisationFailed {
                starts: starts.len(),
            })?;
        let h = Hyperparameters::from_log_vector(kernel, &starts[best].theta)?.check(x.ncols())?;
        let fitted = fit_checked(h, scaling, jitter, x, y)?;
        Ok((fitted, OptimiseReport { starts, best }))
    }
}

/// `θ ↦ (−ln p, −∇ ln p)`, or `None` where the likelihood is not finite.
type Objective<'a> = dyn Fn(&[f64]) -> Option<(f64, Vec<f64>)> + 'a;

/// Projected L-BFGS on the box `[lo, hi]`: the quasi-Newton direction is restricted to the
/// variables not held at a bound by the gradient, and a backtracking Armijo search runs
/// along the projected path `P(x + t d)`.
fn minimise(
    f: &Objective<'_>,
    x0: Vec<f64>,
    lo: &[f64],
    hi: &[f64],
    options: &OptimiseOptions,
) -> StartOutcome {
    let k = x0.len();
    let project = |v: &mut [f64]| {
        for ((vi, &a), &b) in v.iter_mut().zip(lo).zip(hi) {
            *vi = if vi.is_nan() { a } else { vi.clamp(a, b) };
        }
    };
    let mut x = x0;
    project(&mut x);
    let initial = x.clone();
    let mut evaluations = 1;
    let Some((mut fx, mut g)) = f(&x) else {
        return StartOutcome {
            initial,
            theta: x,
            log_marginal_likelihood: f64::NEG_INFINITY,
            iterations: 0,
            evaluations,
            converged: false,
        };
    };
    let mut history: VecDeque<(Vec<f64>, Vec<f64>, f64)> = VecDeque::new();
    let mut converged = false;
    let mut iterations = 0;
    let free = |x: &[f64], g: &[f64], i: usize| {
        lo[i] < hi[i] && !((x[i] <= lo[i] && g[i] > 0.0) || (x[i] >= hi[i] && g[i] < 0.0))
    };
    while iterations < options.max_iterations {
        let pg_norm = (0..k)
            .filter(|&i| free(&x, &g, i))
            .map(|i| g[i].abs())
            .fold(0.0, f64::max);
        if pg_norm <= options.gradient_tolerance {
            converged = true;
            break;
        }
        iterations += 1;
        let mask: Vec<bool> = (0..k).map(|i| free(&x, &g, i)).collect();
        let mut dir = two_loop(&g, &history, &mask);
        let slope: f64 = dir.iter().zip(&g).map(|(d, g)| d * g).sum();
        if slope.is_nan() || slope >= 0.0 || history.is_empty() {
            history.clear();
            dir = (0..k).map(|i| if mask[i] { -g[i] } else { 0.0 }).collect();
        }
        let mut t = if history.is_empty() {
            (1.0 / pg_norm).min(1.0)
        } else {
            1.0
        };
        let mut accepted = None;
        for _ in 0..40 {
            let mut trial: Vec<f64> = x.iter().zip(&dir).map(|(xi, di)| xi + t * di).collect();
            project(&mut trial);
            let step_slope: f64 = trial
                .iter()
                .zip(&x)
                .zip(&g)
                .map(|((a, b), g)| (a - b) * g)
                .sum();
            evaluations += 1;
            if let Some((ft, gt)) = f(&trial)
                && step_slope < 0.0
                && ft <= fx + 1e-4 * step_slope
            {
                accepted = Some((trial, ft, gt));
                break;
            }
            t *= 0.5;
        }
        let Some((xn, fnew, gn)) = accepted else {
            if history.is_empty() {
                break;
            }
            history.clear();
            continue;
        };
        let s: Vec<f64> = xn.iter().zip(&x).map(|(a, b)| a - b).collect();
        let yv: Vec<f64> = gn.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sy: f64 = s.iter().zip(&yv).map(|(a, b)| a * b).sum();
        let yy: f64 = yv.iter().map(|a| a * a).sum();
        if sy > 1e-12 * yy.max(f64::MIN_POSITIVE) {
            if history.len() == options.memory {
                history.pop_front();
            }
            history.push_back((s, yv, 1.0 / sy));
        }
        let decrease = fx - fnew;
        x = xn;
        g = gn;
        let scale = fx.abs().max(fnew.abs()).max(1.0);
        fx = fnew;
        if decrease <= options.relative_tolerance * scale {
            converged = true;
            break;
        }
    }
    StartOutcome {
        initial,
        theta: x,
        log_marginal_likelihood: -fx,
        iterations,
        evaluations,
        converged,
    }
}

/// `−H g` by the L-BFGS two-loop recursion, restricted to the free variables.
fn two_loop(g: &[f64], history: &VecDeque<(Vec<f64>, Vec<f64>, f64)>, mask: &[bool]) -> Vec<f64> {
    let masked = |v: &[f64], w: &[f64]| -> f64 {
        v.iter()
            .zip(w)
            .zip(mask)
            .filter(|(_, m)| **m)
            .map(|((a, b), _)| a * b)
            .sum()
    };
    let mut q: Vec<f64> = g
        .iter()
        .zip(mask)
        .map(|(v, &m)| if m { *v } else { 0.0 })
        .collect();
    let mut alphas = Vec::with_capacity(history.len());
    for (s, y, rho) in history.iter().rev() {
        let a = rho * masked(s, &q);
        for ((qi, yi), &m) in q.iter_mut().zip(y).zip(mask) {
            if m {
                *qi -= a * yi;
            }
        }
        alphas.push(a);
    }
    if let Some((s, y, _)) = history.back() {
        let yy = masked(y, y);
        let sy = masked(s, y);
        if yy > 0.0 && sy > 0.0 {
            let gamma = sy / yy;
            q.iter_mut().for_each(|v| *v *= gamma);
        }
    }
    for ((s, y, rho), a) in history.iter().zip(alphas.iter().rev()) {
        let b = rho * masked(y, &q);
        for ((qi, si), &m) in q.iter_mut().zip(s).zip(mask) {
            if m {
                *qi += (a - b) * si;
            }
        }
    }
    q.iter().map(|v| -v).collect()
}
