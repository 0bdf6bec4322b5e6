//! Gaussian-process regression on [faer]: exact posterior by Cholesky factorisation,
//! an online sliding window updated in O(n²), and marginal-likelihood fitting.
//!
//! # Model
//!
//! Training inputs `X` (n × d, one sample per row), targets `Y` (n × p, one output per
//! column). All outputs share one kernel, one set of hyperparameters and one Cholesky
//! factor. With `r² = Σ_j (x_j − x'_j)²/ℓ_j²` (ARD length scales `ℓ`, or one shared
//! `ℓ`) the covariance is `k(x, x') = σ_f² κ(r²)` with `κ` one of (see [`Kernel`])
//!
//! * squared exponential `exp(−r²/2)`,
//! * Matérn 3/2 `(1 + √3 r) exp(−√3 r)`,
//! * Matérn 5/2 `(1 + √5 r + 5r²/3) exp(−√5 r)`,
//!
//! and observations carry Gaussian noise of variance `σ_n²`. Optionally each output
//! column is standardised first, `y_std = (y − mean)/sd` ([`TargetScaling`]).
//!
//! # Posterior (paper eqs. 3–4)
//!
//! With `K = k(X, X)`, `k* = k(X, x*)` and the Cholesky factor
//! `L Lᵀ = K + (σ_n² + ε) I` (`ε` = jitter, 0 unless escalation was needed,
//! [`JitterPolicy`]):
//!
//! ```text
//! Z = L⁻¹ Y            (n × p)       α = L⁻ᵀ Z = (K + σ²I)⁻¹ Y
//! μ*  = k*ᵀ α          (1 × p)       v = L⁻¹ k*
//! σ*² = k(x*, x*) − vᵀv                (latent; one value, scaled by sd_c² per output)
//! Σ*  = K** − Vᵀ V,  V = L⁻¹ K(X, X*)  (full covariance of a batch)
//! ```
//!
//! No inverse is ever formed for the posterior; only triangular solves. Single-point
//! prediction ([`FittedGp::predict_one_into`], [`OnlineGp::predict_one_into`]) costs
//! O(nd + n² + np) and allocates nothing given a [`PredictWorkspace`]; mean-only
//! prediction costs O(nd + np).
//!
//! # Marginal likelihood
//!
//! ```text
//! ln p(Y | X, θ) = −½ Σ_c ‖z_c‖² − p Σ_i ln L_ii − ½ n p ln 2π
//! ∂/∂θ_i         = ½ tr((ααᵀ − p (K+σ²I)⁻¹) ∂K/∂θ_i)
//! ```
//!
//! over `θ = [ln σ_f², ln ℓ_1 … ln ℓ_m, ln σ_n²]`. [`GpRegressor::optimise`] maximises it
//! with a projected L-BFGS in the box of [`HyperparameterBounds`], from the given
//! hyperparameters plus seeded random restarts.
//!
//! # Online window
//!
//! [`OnlineGp`] keeps `L`, `Z` and the window: appending a sample extends `L` by one row
//! (a forward solve), dropping the oldest is a rank-one update of the trailing block
//! (Givens rotations, also applied to `Z`), and replacing a target adds `(L⁻¹eᵢ)δᵀ` to
//! `Z`; `α` is refreshed lazily. Each equals a batch refit on the window to rounding.
//!
//! # Preconditions and errors
//!
//! Inputs and targets must be finite, the training set non-empty, shapes consistent and
//! hyperparameters positive (validated by [`Hyperparameters::check`]); violations are
//! reported as [`GpError`] values naming what and where, never panics.
//!
//! # Example
//!
//! ```
//! use tactile_gp::{FitOptions, GpRegressor, Hyperparameters, Kernel, MatRef};
//!
//! # fn main() -> Result<(), tactile_gp::GpError> {
//! // Five 1-D inputs, two outputs (sin and cos).
//! let x = [0.0, 0.5, 1.0, 1.5, 2.0];
//! let y: Vec<f64> = x.iter().flat_map(|&t: &f64| [t.sin(), t.cos()]).collect();
//! let x = MatRef::from_row_major_slice(&x, 5, 1);
//! let y = MatRef::from_row_major_slice(&y, 5, 2);
//!
//! let hyper = Hyperparameters::isotropic(Kernel::SquaredExponential, 1.0, 0.7, 1e-6);
//! let gp = GpRegressor::new(hyper, FitOptions::default()).fit(x, y)?;
//!
//! let mut ws = gp.workspace();
//! let (mut mean, mut var) = ([0.0; 2], [0.0; 2]);
//! gp.predict_one_into(&[1.0], &mut ws, &mut mean, &mut var)?;
//! assert!((mean[0] - 1f64.sin()).abs() < 1e-3 && var[0] < 1e-5);
//! # Ok(())
//! # }
//! ```
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod core;
mod error;
mod fitted;
mod kernel;
mod likelihood;
mod online;
mod optimise;
mod scaling;

pub use crate::core::{JitterPolicy, PredictWorkspace};
pub use crate::error::GpError;
pub use crate::fitted::{FitOptions, FittedGp, GpRegressor, JointPrediction, Prediction};
pub use crate::kernel::{CheckedHyperparameters, Hyperparameters, Kernel};
pub use crate::likelihood::LogMarginalLikelihood;
pub use crate::online::{OnlineGp, SampleId};
pub use crate::optimise::{HyperparameterBounds, OptimiseOptions, OptimiseReport, StartOutcome};
pub use crate::scaling::{OutputScaling, TargetScaling};
pub use faer::{Mat, MatRef};
