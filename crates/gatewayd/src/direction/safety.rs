//! The safety hold, its prediction budget and the ramp out of it.
//!
//! The hold engages when a substitute would use more than `N` predictions of
//! the budget, when the predictor fails or yields a non-finite value, or when
//! any channel's predicted variance exceeds the limit (NaN included). Every
//! substitute spends one prediction of the budget and every real sample
//! refunds `N / R` of one (`R` = `recover-samples`), never beyond the full
//! budget: `R` real samples in a row restore all of it, one real sample
//! between long gaps does not, so such a stream cannot keep the predictor in
//! charge. In units of `1/R` prediction, with `s` the amount spent,
//!
//! ```text
//! substitute: s ← s + R,    real: s ← max(0, s − N),    hold when ⌈s/R⌉ > N.
//! ```
//!
//! While it holds, every substitute keeps the last published
//! position, has zero velocity and scales the last force by
//!
//! ```text
//! factor(k) = max(0, 1 − k·T / ramp),    k = sequences since the hold engaged,
//! ```
//!
//! so the force reaches zero after `ramp`. The first real sample releases
//! it, and the output blends from the held values `h` to the real stream `x`
//! over `release-ramp`:
//!
//! ```text
//! out(j) = h + α(j)·(x(j) − h),    α(j) = min(1, (j + 1)·T / release-ramp),
//! ```
//!
//! `j` counting real samples since the release, so neither position nor
//! force steps back to the stream at once. Every output then passes the
//! envelope ([`super::gate`]).

use tactile_signal::MAX_CHANNELS;

use super::gate::Envelope;

/// The safety hold and output envelope of one direction (`[<side>.safety]`).
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyParams {
    /// Predictions of the budget: consecutive substitutions before the
    /// safety hold engages.
    pub max_predictions: u32,
    /// Real samples in a row after which the budget is full again (each
    /// refunds `max_predictions / recover_samples` predictions).
    pub recover_samples: u32,
    /// Predicted variance above which the safety hold engages.
    pub variance_limit: f64,
    /// Time over which the held force ramps to zero.
    pub force_ramp_ns: u64,
    /// Time over which the output blends from the hold back to the stream.
    pub release_ramp_ns: u64,
    /// Bounds and largest change per sample of every channel, schema order.
    pub envelope: Vec<Envelope>,
}

/// Why the safety hold engaged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafetyReason {
    /// More consecutive substitutions than the budget allows.
    TooManyPredictions,
    /// The predicted variance exceeded the bound.
    UncertaintyGate,
    /// The predictor could not predict.
    PredictorFailed,
    /// The predictor's mean or variance was NaN or infinite.
    NonFinitePrediction,
}

impl SafetyReason {
    /// Label for logs and events.
    pub const fn label(self) -> &'static str {
        match self {
            SafetyReason::TooManyPredictions => "too-many-predictions",
            SafetyReason::UncertaintyGate => "uncertainty-gate",
            SafetyReason::PredictorFailed => "predictor-failed",
            SafetyReason::NonFinitePrediction => "non-finite-prediction",
        }
    }
}

/// What the predictor returned for one substitute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Prediction {
    /// A finite mean and variance.
    Finite,
    /// An error.
    Failed,
    /// A mean or variance that is not finite.
    NonFinite,
}

impl SafetyParams {
    /// Whether a substitute must engage the hold, and why: `spent` counts
    /// this substitute in the budget.
    pub(crate) fn trip(
        &self,
        prediction: Prediction,
        spent: u32,
        variance: &[f64],
    ) -> Option<SafetyReason> {
        match prediction {
            Prediction::Failed => Some(SafetyReason::PredictorFailed),
            Prediction::NonFinite => Some(SafetyReason::NonFinitePrediction),
            Prediction::Finite if spent > self.max_predictions => {
                Some(SafetyReason::TooManyPredictions)
            }
            Prediction::Finite
                if variance
                    .iter()
                    .any(|v| v.is_nan() || *v > self.variance_limit) =>
            {
                Some(SafetyReason::UncertaintyGate)
            }
            Prediction::Finite => None,
        }
    }
}

/// The prediction budget of a session, spent in units of `1/R` prediction
/// (see the module docs).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Budget {
    spent: u64,
}

impl Budget {
    /// A substitute spends one prediction; returns the predictions spent
    /// (rounded up).
    pub(crate) fn spend(&mut self, recover: u32) -> u32 {
        let r = u64::from(recover.max(1));
        self.spent = self.spent.saturating_add(r);
        u32::try_from(self.spent.div_ceil(r)).unwrap_or(u32::MAX)
    }

    /// A real sample was published: it refunds `N/R` of a prediction.
    pub(crate) fn real(&mut self, max_predictions: u32) {
        self.spent = self.spent.saturating_sub(u64::from(max_predictions));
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
        let k = sequence.saturating_sub(self.start_sequence);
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

    /// The safe state the stream ends in: position held, velocity and force zero.
    pub(crate) fn safe_state(
        &self,
        velocity_channels: &[usize],
        force_channels: &[usize],
    ) -> [f64; MAX_CHANNELS] {
        let mut values = self.values;
        for &c in velocity_channels.iter().chain(force_channels) {
            values[c] = 0.0;
        }
        values
    }
}

/// The blend out of a released hold.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Release {
    pub(crate) start_sequence: u64,
    pub(crate) from: [f64; MAX_CHANNELS],
}

impl Release {
    /// Blends `values` (real sample `sequence`) from the held output; returns
    /// whether the blend is complete (the values are the stream's).
    pub(crate) fn blend(
        &self,
        sequence: u64,
        period_ns: u64,
        ramp_ns: u64,
        values: &mut [f64; MAX_CHANNELS],
    ) -> bool {
        let j = sequence
            .saturating_sub(self.start_sequence)
            .saturating_add(1);
        let alpha = (j.saturating_mul(period_ns) as f64 / ramp_ns.max(1) as f64).min(1.0);
        if alpha >= 1.0 {
            return true;
        }
        for (v, h) in values.iter_mut().zip(&self.from) {
            *v = h + alpha * (*v - h);
        }
        false
    }
}
