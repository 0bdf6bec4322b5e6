//! The safety hold and the output limits.
//!
//! The hold engages when a substitute would be the `(N+1)`-th in a row, when
//! the predictor fails, or when any channel's predicted variance exceeds the
//! limit (NaN included). While it holds, every substitute keeps the last
//! published position, has zero velocity and scales the last force by
//!
//! ```text
//! factor(k) = max(0, 1 − k·T / ramp),    k = sequences since the hold engaged,
//! ```
//!
//! so the force reaches zero after `ramp`. The first real sample releases it.

use tactile_signal::MAX_CHANNELS;

/// The safety hold and output limits of one direction (`[<side>.safety]`).
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyParams {
    /// Consecutive substitutions before the safety hold engages.
    pub max_predictions: u32,
    /// Predicted variance above which the safety hold engages.
    pub variance_limit: f64,
    /// Time over which the held force ramps to zero.
    pub force_ramp_ns: u64,
    /// |value| bound per channel applied to every output.
    pub output_limit: Vec<f64>,
}

/// Why the safety hold engaged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafetyReason {
    /// More consecutive substitutions than allowed.
    TooManyPredictions,
    /// The predicted variance exceeded the bound.
    UncertaintyGate,
    /// The predictor could not predict.
    PredictorFailed,
}

impl SafetyReason {
    /// Label for logs and events.
    pub const fn label(self) -> &'static str {
        match self {
            SafetyReason::TooManyPredictions => "too-many-predictions",
            SafetyReason::UncertaintyGate => "uncertainty-gate",
            SafetyReason::PredictorFailed => "predictor-failed",
        }
    }
}

impl SafetyParams {
    /// Whether a substitute must engage the hold, and why: `predicted` is
    /// whether the predictor produced `variance`, `consecutive` counts this
    /// substitute.
    pub(crate) fn trip(
        &self,
        predicted: bool,
        consecutive: u32,
        variance: &[f64],
    ) -> Option<SafetyReason> {
        if !predicted {
            Some(SafetyReason::PredictorFailed)
        } else if consecutive > self.max_predictions {
            Some(SafetyReason::TooManyPredictions)
        } else if variance
            .iter()
            .any(|v| v.is_nan() || *v > self.variance_limit)
        {
            Some(SafetyReason::UncertaintyGate)
        } else {
            None
        }
    }

    /// Clamps every value to its channel's limit; returns how many it changed.
    pub(crate) fn clamp(&self, values: &mut [f64; MAX_CHANNELS]) -> u64 {
        let mut clamped = 0;
        for (v, limit) in values.iter_mut().zip(&self.output_limit) {
            if v.abs() > *limit {
                *v = v.clamp(-limit, *limit);
                clamped += 1;
            }
        }
        clamped
    }
}

/// An engaged hold: where it started and the output it holds.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hold {
    pub(crate) start_sequence: u64,
    pub(crate) values: [f64; MAX_CHANNELS],
}

impl Hold {
    /// The held output for `sequence`, and whether its force has started to
    /// decay.
    pub(crate) fn output(
        &self,
        sequence: u64,
        period_ns: u64,
        force_ramp_ns: u64,
        velocity_channels: &[usize],
        force_channels: &[usize],
    ) -> ([f64; MAX_CHANNELS], bool) {
        let k = sequence - self.start_sequence;
        let elapsed = k.saturating_mul(period_ns) as f64;
        let ramp = force_ramp_ns.max(1) as f64;
        let factor = (1.0 - elapsed / ramp).max(0.0);
        let mut values = self.values;
        for &c in velocity_channels {
            values[c] = 0.0;
        }
        for &c in force_channels {
            values[c] *= factor;
        }
        (values, factor < 1.0)
    }
}
