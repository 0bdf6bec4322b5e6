//! The online GP's configuration and its validation.

use serde::{Deserialize, Serialize};
use tactile_gp::{Hyperparameters, Kernel, OptimiseOptions};

use crate::error::BuildError;

/// Where the hyperparameter refit runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RefitMode {
    /// On a worker thread: `observe` hands it a copy of the window and, on a
    /// later call, applies the result (one O(n³) refactorisation); no call
    /// waits for the optimiser. The gateway's mode.
    #[default]
    Background,
    /// Inside the `observe` that triggers it: deterministic, for tests and
    /// offline evaluation; that call costs the whole optimisation.
    Inline,
    /// Never: the initial hyperparameters are kept.
    Off,
}

/// What the online GP regresses on its features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GpTarget {
    /// The next sample itself, as the paper's oracle does. Far from the
    /// window's data the posterior mean reverts to the mean of the
    /// window's targets: after a contact event, the level before it.
    Level,
    /// The next sample's change from the newest one. The hold is then the
    /// prior mean: far from its data the prediction reverts to holding the
    /// last sample, so the fallback is never much worse than the hold it
    /// stands in for. The gateway's default.
    #[default]
    Increment,
}

/// Configuration of an [`OnlineGpPredictor`](super::OnlineGpPredictor)
/// (serde, kebab-case).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct GpConfig {
    /// Training pairs kept (the paper's sliding window), `n`.
    pub window: usize,
    /// Past samples per feature vector, `W`.
    pub lags: usize,
    /// Columns of the schema the features use (all when empty).
    pub input_channels: Vec<usize>,
    /// What the GP regresses: the next sample or its increment.
    pub target: GpTarget,
    /// Samples between hyperparameter refits (the paper's 10).
    pub refit_every: usize,
    /// Where the refit runs.
    pub refit: RefitMode,
    /// The optimiser's bounds and budget per refit (warm-started from the
    /// current hyperparameters; `max-iterations` bounds its cost).
    pub optimiser: OptimiseOptions,
    /// Covariance family (isotropic: one length scale on standardised features).
    pub kernel: Kernel,
    /// Initial length scale, in standard deviations of a feature.
    pub length_scale: f64,
    /// Initial signal variance (targets are standardised).
    pub signal_variance: f64,
    /// Initial noise variance (targets are standardised).
    pub noise_variance: f64,
    /// Samples a pair waits before it enters the window, so that late
    /// corrections up to this lateness touch no pair already in it (see
    /// [`OnlineGpPredictor`](super::OnlineGpPredictor)).
    pub train_lag: usize,
    /// Pairs needed before the first prediction.
    pub min_pairs: usize,
}

impl Default for GpConfig {
    fn default() -> Self {
        GpConfig {
            window: 100,
            lags: 10,
            input_channels: Vec::new(),
            target: GpTarget::Increment,
            refit_every: 10,
            refit: RefitMode::Background,
            optimiser: OptimiseOptions {
                restarts: 0,
                max_iterations: 30,
                ..OptimiseOptions::default()
            },
            kernel: Kernel::SquaredExponential,
            length_scale: 3.0,
            signal_variance: 1.0,
            noise_variance: 1e-4,
            train_lag: 10,
            min_pairs: 10,
        }
    }
}

pub(super) fn config_error(field: &str, message: impl Into<String>) -> BuildError {
    BuildError::Config {
        field: field.into(),
        message: message.into(),
    }
}

impl GpConfig {
    /// Checks the configuration for a side with `channels` channels;
    /// returns the schema columns the features use, in feature order.
    pub(super) fn check(&self, channels: usize) -> Result<Vec<usize>, BuildError> {
        if channels == 0 {
            return Err(config_error("channels", "at least one channel is needed"));
        }
        for (field, value) in [
            ("window", self.window),
            ("lags", self.lags),
            ("refit-every", self.refit_every),
            ("min-pairs", self.min_pairs),
        ] {
            if value == 0 {
                return Err(config_error(field, "must be at least 1"));
            }
        }
        if self.min_pairs > self.window {
            return Err(config_error(
                "min-pairs",
                format!("{} exceeds window = {}", self.min_pairs, self.window),
            ));
        }
        let columns: Vec<usize> = if self.input_channels.is_empty() {
            (0..channels).collect()
        } else {
            self.input_channels.clone()
        };
        for (i, &c) in columns.iter().enumerate() {
            if c >= channels {
                return Err(config_error(
                    &format!("input-channels[{i}]"),
                    format!("column {c} is out of range for {channels} channels"),
                ));
            }
            if columns[..i].contains(&c) {
                return Err(config_error(
                    &format!("input-channels[{i}]"),
                    format!("column {c} is listed twice"),
                ));
            }
        }
        Ok(columns)
    }

    /// The hyperparameters before the first refit, checked for features
    /// of `d` values.
    pub(super) fn initial_hyperparameters(&self, d: usize) -> Result<Hyperparameters, BuildError> {
        let hyper = Hyperparameters::isotropic(
            self.kernel,
            self.signal_variance,
            self.length_scale,
            self.noise_variance,
        );
        hyper
            .check(d)
            .map_err(|e| config_error("kernel", e.to_string()))?;
        Ok(hyper)
    }
}
