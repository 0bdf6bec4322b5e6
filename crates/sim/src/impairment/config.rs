//! The raw, serde-facing impairment parameters and their validation.

use rand_distr::Pareto;
use serde::{Deserialize, Serialize};

use super::ImpairmentError;
use super::model::{Impairment, Jitter, LossModel};

/// The whole impairment of one direction of a link (raw, as written in TOML).
/// Validate it with [`ImpairmentConfig::validate`] before use.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct ImpairmentConfig {
    /// Which samples are lost.
    #[serde(default)]
    pub loss: LossConfig,
    /// How long delivered samples take.
    #[serde(default)]
    pub delay: DelayConfig,
    /// Explicit reordering on top of the one jitter causes.
    #[serde(default)]
    pub reorder: ReorderConfig,
    /// Duplicated deliveries.
    #[serde(default)]
    pub duplicate: DuplicateConfig,
}

/// The loss process.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(
    tag = "model",
    rename_all = "kebab-case",
    rename_all_fields = "kebab-case",
    deny_unknown_fields
)]
pub enum LossConfig {
    /// Nothing is lost.
    #[default]
    None,
    /// Independent losses.
    Bernoulli {
        /// Probability that a sample is lost, in `[0, 1]`.
        probability: f64,
    },
    /// Two-state Markov (burst) losses.
    GilbertElliott {
        /// `P(good → bad)` per sample, in `(0, 1]`.
        p_good_to_bad: f64,
        /// `P(bad → good)` per sample, in `(0, 1]`.
        p_bad_to_good: f64,
        /// Loss probability in the good state, in `[0, 1]` (default 0).
        #[serde(default)]
        loss_in_good: f64,
        /// Loss probability in the bad state, in `[0, 1]` (default 1).
        #[serde(default = "one")]
        loss_in_bad: f64,
    },
}

fn one() -> f64 {
    1.0
}

/// Delay = a constant plus jitter.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct DelayConfig {
    /// The constant part, ms, `≥ 0`.
    #[serde(default)]
    pub base_ms: f64,
    /// The random part.
    #[serde(default)]
    pub jitter: JitterConfig,
}

/// The random part of the delay.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(
    tag = "model",
    rename_all = "kebab-case",
    rename_all_fields = "kebab-case",
    deny_unknown_fields
)]
pub enum JitterConfig {
    /// A constant delay.
    #[default]
    None,
    /// Normal jitter around the base, the delay truncated at zero.
    Normal {
        /// Standard deviation, ms, `> 0`.
        std_ms: f64,
    },
    /// Heavy-tailed (Lomax / Pareto II) jitter added to the base.
    Pareto {
        /// Scale `x_m`, ms, `> 0`.
        scale_ms: f64,
        /// Tail index `α > 0` (smaller is heavier).
        shape: f64,
    },
}

/// Explicit reordering: some samples are held back by an extra delay.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct ReorderConfig {
    /// Probability that a sample is held back, in `[0, 1]`.
    #[serde(default)]
    pub probability: f64,
    /// The extra delay of a held-back sample, ms (`> 0` when `probability > 0`).
    #[serde(default)]
    pub extra_delay_ms: f64,
}

/// Duplicated deliveries.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct DuplicateConfig {
    /// Probability that a delivered sample arrives twice, in `[0, 1]`.
    #[serde(default)]
    pub probability: f64,
}

fn probability(field: &'static str, value: f64) -> Result<f64, ImpairmentError> {
    if (0.0..=1.0).contains(&value) {
        Ok(value)
    } else {
        Err(ImpairmentError::InvalidParameter {
            field,
            value,
            reason: "a probability must lie in [0, 1]",
        })
    }
}

fn transition(field: &'static str, value: f64) -> Result<f64, ImpairmentError> {
    if value > 0.0 && value <= 1.0 {
        Ok(value)
    } else {
        Err(ImpairmentError::InvalidParameter {
            field,
            value,
            reason: "a transition probability must lie in (0, 1] (0 would freeze the chain)",
        })
    }
}

fn non_negative(field: &'static str, value: f64) -> Result<f64, ImpairmentError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ImpairmentError::InvalidParameter {
            field,
            value,
            reason: "must be finite and non-negative",
        })
    }
}

fn positive(field: &'static str, value: f64) -> Result<f64, ImpairmentError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ImpairmentError::InvalidParameter {
            field,
            value,
            reason: "must be finite and positive",
        })
    }
}

impl ImpairmentConfig {
    /// Parses a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, ImpairmentError> {
        toml::from_str(text).map_err(|source| ImpairmentError::Toml {
            origin: "<string>".to_owned(),
            source,
        })
    }

    /// Reads and parses a TOML file.
    pub fn from_toml_path(path: impl AsRef<std::path::Path>) -> Result<Self, ImpairmentError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ImpairmentError::Io {
            path: path.to_owned(),
            source,
        })?;
        toml::from_str(&text).map_err(|source| ImpairmentError::Toml {
            origin: path.display().to_string(),
            source,
        })
    }

    /// Checks every parameter and returns the usable model.
    pub fn validate(&self) -> Result<Impairment, ImpairmentError> {
        let loss = match self.loss {
            LossConfig::None => LossModel::None,
            LossConfig::Bernoulli { probability: p } => LossModel::Bernoulli {
                probability: probability("loss.probability", p)?,
            },
            LossConfig::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_in_good,
                loss_in_bad,
            } => LossModel::GilbertElliott {
                p_good_to_bad: transition("loss.p-good-to-bad", p_good_to_bad)?,
                p_bad_to_good: transition("loss.p-bad-to-good", p_bad_to_good)?,
                loss_in_good: probability("loss.loss-in-good", loss_in_good)?,
                loss_in_bad: probability("loss.loss-in-bad", loss_in_bad)?,
            },
        };
        let base_ms = non_negative("delay.base-ms", self.delay.base_ms)?;
        let jitter = match self.delay.jitter {
            JitterConfig::None => Jitter::None,
            JitterConfig::Normal { std_ms } => Jitter::Normal {
                std_ms: positive("delay.jitter.std-ms", std_ms)?,
            },
            JitterConfig::Pareto { scale_ms, shape } => {
                let scale_ms = positive("delay.jitter.scale-ms", scale_ms)?;
                let shape = positive("delay.jitter.shape", shape)?;
                let pareto = Pareto::new(scale_ms, shape).map_err(|_| {
                    ImpairmentError::InvalidParameter {
                        field: "delay.jitter",
                        value: shape,
                        reason: "not a valid Pareto distribution",
                    }
                })?;
                Jitter::Pareto { scale_ms, pareto }
            }
        };
        let reorder_probability = probability("reorder.probability", self.reorder.probability)?;
        let reorder_extra_ms = if reorder_probability > 0.0 {
            positive("reorder.extra-delay-ms", self.reorder.extra_delay_ms)?
        } else {
            non_negative("reorder.extra-delay-ms", self.reorder.extra_delay_ms)?
        };
        let duplicate_probability =
            probability("duplicate.probability", self.duplicate.probability)?;
        Ok(Impairment {
            config: *self,
            loss,
            base_ms,
            jitter,
            reorder_probability,
            reorder_extra_ms,
            duplicate_probability,
        })
    }
}
