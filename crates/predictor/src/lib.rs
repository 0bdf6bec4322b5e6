//! tactile-predictor: predictors of a side's next samples behind one
//! [`Predictor`] trait — zero-order hold, linear extrapolation, the online
//! Gaussian process, and ONNX networks from a model bundle (FC, ResNet on a
//! window; LSTM streaming) — plus a [`FallbackChain`] with an uncertainty
//! gate (the first member that passes, or per channel an online choice
//! from the members' recent errors against the late truths: [`select`]) and the
//! gateway's [`PredictorSpec`]. A [`ThreadedPredictor`] runs any of them on
//! a thread of its own, so that a prediction at a deadline is a copy.
//!
//! # History
//!
//! A predictor holds consecutive samples `s(n−m+1) … s(n)` of one side,
//! each real or *provisional* (its own prediction for a sample that missed
//! its deadline). `predict_next` returns `ŝ(n+1)` with a per-channel
//! variance and appends it as provisional; `correct` puts a late true
//! sample in its place; `forecast(k)` returns `ŝ(n+1) … ŝ(n+k)` without
//! changing anything and equals `k` consecutive `predict_next` calls.
//!
//! # The predictors
//!
//! * [`ZeroOrderHold`]: `ŝ(n+k) = s(n)`, variance `k σ₁²` (random walk);
//! * [`LinearExtrapolation`]: `ŝ(n+k) = s(n) + k (s(n) − s(n−1))`,
//!   variance `σ₂² k(k+1)(2k+1)/6` (integrated random walk); `σ₁²`, `σ₂²`
//!   are mean squared first and second differences of recent real samples,
//!   `k` counts from the newest real sample;
//! * [`OnlineGpPredictor`]: the GP posterior (paper eqs. 3–4)
//!   `μ* = k*ᵀ (K + σ²I)⁻¹ Y`, `σ*² = k** − k*ᵀ (K + σ²I)⁻¹ k*` over a
//!   sliding window of pairs (last `W` samples → next sample), updated in
//!   O(n²) per sample;
//! * [`OnnxPredictor`]: a network predicting `H` steps as mean and log
//!   variance, `y = μ_out + σ_out m`, `var = σ_out² exp(log_var)`.
//!
//! # Running a network
//!
//! tract-onnx parses the bundle's ONNX graph, fixes its shapes for batch 1
//! and declutters it. Two executors can run the result ([`Engine`]): a
//! [`StaticPlan`](tactile_plan::StaticPlan) (crate `tactile-plan`), which
//! gives every value a fixed range of one arena and packs every constant
//! matrix once for a blocked matrix-vector kernel (the default: nothing
//! allocates per run), and tract's optimised plan, used for a graph the
//! static plan does not cover. A bundle's golden
//! cases are checked on both when loading.
//!
//! # Errors
//!
//! Three types, one per phase. [`BundleError`]: a model bundle rejected
//! while loading, naming the file and field. [`BuildError`]: a
//! [`PredictorSpec`] or constructor argument refused, naming the field
//! (`members[0].bundle`, `variance-bound[3]`). [`PredictError`]: a sample
//! refused by `observe`, `predict_next`, `forecast`, `correct` or
//! `prepare` — small and `Copy`, with no strings, so that the per-sample
//! path allocates nothing even when it fails.
//!
//! # Example
//!
//! ```
//! use tactile_predictor::{Predictor, PredictorSpec, build};
//! use tactile_signal::{Schema, Side};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let schema = Schema::one_dof(Side::Operator);
//! let spec: PredictorSpec = toml::from_str(
//!     r#"
//!     kind = "chain"
//!     variance-bound = 1.0
//!     members = [{ kind = "linear" }, { kind = "zoh" }]
//!     "#,
//! )?;
//! let mut predictor = build(&spec, &schema)?;
//! for seq in 0..5 {
//!     let t = seq as f64;
//!     predictor.observe(seq, &[t, 1.0, 0.0])?;
//! }
//! let (mut mean, mut variance) = ([0.0; 3], [0.0; 3]);
//! predictor.predict_next(5, &mut mean, &mut variance)?;
//! assert_eq!(mean, [5.0, 1.0, 0.0]);
//! // The sample arrives late after all: it replaces the prediction.
//! predictor.correct(5, &[5.5, 1.0, 0.0])?;
//! # Ok(())
//! # }
//! ```
#![deny(missing_docs)]
#![forbid(unsafe_code)]

mod bundle;
mod chain;
mod error;
mod extrapolate;
mod gp;
mod history;
mod onnx;
mod predict;
pub mod select;
mod spec;
pub mod stack;
mod threaded;

pub use bundle::{
    Architecture, BUNDLE_FORMAT_VERSION, Bundle, BundleMetadata, BundleNormalisation, Engine,
    Golden, GoldenCase, LstmShape, Training,
};
pub use chain::{FallbackChain, VarianceBound};
pub use error::{BuildError, BundleError, InferenceFault, PredictError};
pub use extrapolate::{DEFAULT_RESIDUAL_WINDOW, LinearExtrapolation, ZeroOrderHold};
pub use gp::{GpConfig, GpTarget, OnlineGpPredictor, RefitMode};
pub use onnx::{LSTM_REPLAY, OnnxPredictor};
pub use predict::{OutputRejections, Predictor, check_prediction};
pub use select::{Selection, WEIGHT_RATIO};
pub use spec::{DEFAULT_HALF_LIFE, GpSpec, PredictorSpec, build};
pub use stack::{STACK_HALF_LIFE, STACK_RIDGE, STACK_WARM_UP};
pub use threaded::{QUEUE_CAPACITY, ThreadedPredictor};
