//! INTERIM stand-ins for `tactile-predictor` (the agreed `Predictor` trait and
//! the two extrapolators) and for the peers' impairment, which were not
//! committed when this crate was written. The trait is exactly the one in
//! `/work/interfaces.md`, so switching is a change of `use` lines. Remove
//! this module once the predictor crate lands.

use tactile_signal::PredictorId;

/// Errors of the interim predictors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PredictError {
    /// Not enough history to predict.
    #[error("the predictor has no history yet")]
    NoHistory,
}

/// The agreed predictor interface (interfaces.md).
pub trait Predictor: Send {
    /// Which predictor.
    fn id(&self) -> PredictorId;
    /// Channels predicted.
    fn channels(&self) -> usize;
    /// A real sample arrived in time.
    fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError>;
    /// Predict `seq` and append it provisionally.
    fn predict_next(
        &mut self,
        seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError>;
    /// A late truth for a predicted `seq`.
    fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError>;
    /// Forget the history.
    fn reset(&mut self);
}

/// Zero-order hold over a two-sample history, linear extrapolation optional.
#[derive(Debug, Clone)]
pub struct Extrapolator {
    linear: bool,
    channels: usize,
    last: Vec<f64>,
    prev: Vec<f64>,
    len: usize,
    steps_predicted: usize,
}

impl Extrapolator {
    /// Zero-order hold (`linear = false`) or linear extrapolation.
    pub fn new(channels: usize, linear: bool) -> Extrapolator {
        Extrapolator {
            linear,
            channels,
            last: vec![0.0; channels],
            prev: vec![0.0; channels],
            len: 0,
            steps_predicted: 0,
        }
    }
    fn push(&mut self, values: &[f64]) {
        std::mem::swap(&mut self.last, &mut self.prev);
        self.last.copy_from_slice(&values[..self.channels]);
        self.len = (self.len + 1).min(2);
    }
}

impl Predictor for Extrapolator {
    fn id(&self) -> PredictorId {
        if self.linear {
            PredictorId::Linear
        } else {
            PredictorId::Zoh
        }
    }
    fn channels(&self) -> usize {
        self.channels
    }
    fn observe(&mut self, _seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.push(values);
        self.steps_predicted = 0;
        Ok(())
    }
    fn predict_next(
        &mut self,
        _seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        if self.len == 0 {
            return Err(PredictError::NoHistory);
        }
        self.steps_predicted += 1;
        let k = self.steps_predicted as f64;
        for c in 0..self.channels {
            let slope = if self.linear && self.len == 2 {
                self.last[c] - self.prev[c]
            } else {
                0.0
            };
            mean[c] = self.last[c] + slope;
            variance[c] = 1e-6 * k;
        }
        let predicted = mean[..self.channels].to_vec();
        self.push(&predicted);
        Ok(())
    }
    fn correct(&mut self, _seq: u64, _values: &[f64]) -> Result<(), PredictError> {
        Ok(())
    }
    fn reset(&mut self) {
        self.len = 0;
        self.steps_predicted = 0;
    }
}

/// Network impairment applied before sending (a Gilbert–Elliott
/// burst model plus Bernoulli loss and uniform jitter, until the signal
/// crate's impairment models land).
#[derive(Debug, Clone, PartialEq)]
pub struct Impairment {
    /// Independent loss probability per sample.
    pub loss: f64,
    /// Probability per sample of entering a loss burst.
    pub burst_start: f64,
    /// Mean burst length, samples.
    pub burst_length: f64,
    /// Constant delay, µs.
    pub delay_us: f64,
    /// Uniform extra delay in [0, jitter), µs.
    pub jitter_us: f64,
    /// The first samples pass unimpaired (the stream's handshake).
    pub clean_start: u64,
    /// RNG seed.
    pub seed: u64,
}
