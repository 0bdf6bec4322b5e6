use tactile_signal::PredictorId;

use crate::error::PredictError;

/// Counts of member predictions refused for a non-finite output, by which
/// output was not finite (the mean is checked first).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OutputRejections {
    /// A mean value was NaN or infinite.
    pub non_finite_mean: u64,
    /// The mean was finite, a variance was NaN or infinite.
    pub non_finite_variance: u64,
}

impl OutputRejections {
    /// Sums two counts.
    pub fn plus(self, other: OutputRejections) -> OutputRejections {
        OutputRejections {
            non_finite_mean: self.non_finite_mean + other.non_finite_mean,
            non_finite_variance: self.non_finite_variance + other.non_finite_variance,
        }
    }
}

/// The first value of a prediction that cannot be used, mean before
/// variance, as the error that refuses it: a mean that is not finite, or a
/// variance that is NaN or negative. An infinite variance is allowed: it is
/// how the extrapolations say "unknown" before they have seen enough
/// samples, it never passes an uncertainty gate, and the gateway publishes
/// it as its largest finite value.
pub fn check_prediction(mean: &[f64], variance: &[f64]) -> Result<(), PredictError> {
    let first = |output: &'static str, values: &[f64]| {
        values
            .iter()
            .enumerate()
            .find(|&(_, &v)| {
                if output == "mean" {
                    !v.is_finite()
                } else {
                    v.is_nan() || v < 0.0
                }
            })
            .map(|(channel, &value)| PredictError::NonFiniteOutput {
                output,
                channel,
                value,
            })
    };
    match first("mean", mean).or_else(|| first("variance", variance)) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// A predictor of one side's next samples, fed the samples that arrive.
///
/// The predictor keeps a history of consecutive samples: real ones
/// ([`observe`](Predictor::observe)) and provisional ones, its own
/// predictions standing in for samples that missed their deadline
/// ([`predict_next`](Predictor::predict_next)). When the true value of a
/// provisional sample arrives late, [`correct`](Predictor::correct) puts it
/// in its place; later predictions see the corrected history.
///
/// Buffers: `values` holds exactly [`channels`](Predictor::channels)
/// values in schema order; `mean` and `variance` hold at least as many as
/// the call writes (`channels`, or `steps * channels` row-major for
/// [`forecast`](Predictor::forecast)), so a wire sample's fixed arrays can
/// be passed directly. A call that returns an error changes nothing.
pub trait Predictor: Send {
    /// The predictor that produced the latest prediction (for the wire
    /// `Sample::predictor` field).
    fn id(&self) -> PredictorId;

    /// Channels of the side it predicts (schema order).
    fn channels(&self) -> usize;

    /// A real sample `seq` arrived before its deadline: append it to the history.
    ///
    /// `seq` must follow the history (any `seq` after construction or
    /// [`reset`](Predictor::reset)).
    fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError>;

    /// Predict sample `seq` (the one right after the history) and append
    /// the prediction to the history as provisional.
    fn predict_next(
        &mut self,
        seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError>;

    /// Forecast the next `steps` samples without changing the history;
    /// row-major `steps × channels`. Row `i` equals what the `i + 1`-th of
    /// `steps` consecutive [`predict_next`](Predictor::predict_next) calls
    /// would return.
    fn forecast(
        &mut self,
        steps: usize,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError>;

    /// The true sample for an earlier predicted `seq` arrived late: it
    /// replaces the provisional value in the history. A sample older than
    /// the history the predictor keeps changes nothing and is not an error.
    fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError>;

    /// Computes, ahead of its deadline, what the next
    /// [`predict_next`](Predictor::predict_next) will return, so that the
    /// call at the deadline is a copy. The gateway calls it after forwarding
    /// real samples, in the slack before the next deadline. Changes no
    /// history and no result; an error here is the error `predict_next`
    /// would return. The default does nothing (for predictors whose
    /// prediction is cheap).
    fn prepare(&mut self) -> Result<(), PredictError> {
        Ok(())
    }

    /// Predictions that a member of this predictor made but that were not
    /// used because their mean or variance was not finite, since
    /// construction. Only a [`FallbackChain`](crate::FallbackChain) falls
    /// through; a single predictor reports nothing here (its caller sees the
    /// output itself).
    fn output_rejections(&self) -> OutputRejections {
        OutputRejections::default()
    }

    /// Hands over the work the calls so far queued: a
    /// [`ThreadedPredictor`](crate::ThreadedPredictor) wakes its thread for
    /// a prediction only here (or at its next call). The gateway calls it
    /// once the substitute is published, so that the wake-up is not on the
    /// way to the output. The default does nothing.
    fn flush(&mut self) {}

    /// Predictions that were not ready when asked for and came from a
    /// stand-in instead, since construction: a
    /// [`ThreadedPredictor`](crate::ThreadedPredictor)'s thread still
    /// computing at the deadline. Predictors that compute on the caller's
    /// thread report none.
    fn late_predictions(&self) -> u64 {
        0
    }

    /// Forget the history (and any carried network state); the next
    /// `observe` may have any sequence number.
    fn reset(&mut self);
}

/// Writes a `steps × n` row-major forecast by calling `step(seq, mean_row,
/// variance_row)` for `seq = first, first + 1, …`, stopping at the first
/// error. For predictors whose forecast is, by definition, repeated
/// `predict_next` on a saved copy of their state (the caller restores it).
pub(crate) fn forecast_by_steps(
    first: u64,
    steps: usize,
    n: usize,
    mean: &mut [f64],
    variance: &mut [f64],
    mut step: impl FnMut(u64, &mut [f64], &mut [f64]) -> Result<(), PredictError>,
) -> Result<(), PredictError> {
    for (row, seq) in (first..).take(steps).enumerate() {
        step(
            seq,
            &mut mean[row * n..(row + 1) * n],
            &mut variance[row * n..(row + 1) * n],
        )?;
    }
    Ok(())
}
