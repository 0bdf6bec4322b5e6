use tactile_signal::PredictorId;

use crate::error::{BuildError, PredictError};
use crate::history::{History, check_outputs};
use crate::predict::Predictor;

/// Residuals used for the innovation variance when none is configured.
pub const DEFAULT_RESIDUAL_WINDOW: usize = 32;

/// Which polynomial the history is extrapolated with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Order {
    /// Degree 0: repeat the last sample.
    Hold,
    /// Degree 1: continue the line through the last two samples.
    Line,
}

impl Order {
    /// Variance of the `k`-step forecast error, in units of the innovation
    /// variance, under the random walk of matching order the extrapolation
    /// is optimal for: `k` for a random walk (hold), `k(k+1)(2k+1)/6` for an
    /// integrated random walk (line): the `j`-th future innovation of the
    /// slope enters the `k`-step error with weight `k - j + 1`.
    fn variance_factor(self, k: f64) -> f64 {
        match self {
            Order::Hold => k,
            Order::Line => k * (k + 1.0) * (2.0 * k + 1.0) / 6.0,
        }
    }

    fn difference_order(self) -> usize {
        match self {
            Order::Hold => 1,
            Order::Line => 2,
        }
    }
}

#[derive(Debug, Clone)]
struct Extrapolation {
    order: Order,
    history: History,
    residual_window: usize,
    /// Innovation variance per channel from the newest real samples; kept
    /// across predictions so that a run of provisional samples that pushes
    /// every real one out of the ring does not lose it.
    innovation: Vec<f64>,
    /// Whether `innovation` rests on at least one residual.
    innovation_known: bool,
    innovation_scratch: Vec<f64>,
    /// Scratch for stepping the line forward (`forecast` must equal
    /// repeated `predict_next` bit for bit, so both step the same way).
    line_previous: Vec<f64>,
    line_last: Vec<f64>,
}

impl Extrapolation {
    fn new(order: Order, channels: usize, residual_window: usize) -> Result<Self, BuildError> {
        if channels == 0 {
            return Err(BuildError::Config {
                field: "channels".into(),
                message: "a predictor needs at least one channel".into(),
            });
        }
        if residual_window == 0 {
            return Err(BuildError::Config {
                field: "residual-window".into(),
                message: "must be at least 1".into(),
            });
        }
        Ok(Extrapolation {
            order,
            history: History::new(channels, residual_window + order.difference_order()),
            residual_window,
            innovation: vec![0.0; channels],
            innovation_known: false,
            innovation_scratch: vec![0.0; channels],
            line_previous: vec![0.0; channels],
            line_last: vec![0.0; channels],
        })
    }

    fn name(&self) -> &'static str {
        match self.order {
            Order::Hold => "zero-order hold",
            Order::Line => "linear extrapolation",
        }
    }

    fn needed(&self) -> usize {
        match self.order {
            Order::Hold => 1,
            Order::Line => 2,
        }
    }

    fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.history.check_values(seq, values)?;
        self.history.check_next(seq)?;
        self.history.push(seq, values, false);
        self.refresh_innovation();
        Ok(())
    }

    /// Recomputes the innovation variance after the real samples changed.
    /// When the ring holds no residual between real samples (a long run of
    /// provisional ones), the previous estimate stays.
    fn refresh_innovation(&mut self) {
        if self
            .history
            .innovation_variance(
                self.order.difference_order(),
                self.residual_window,
                &mut self.innovation_scratch,
            )
            .is_some()
        {
            self.innovation.copy_from_slice(&self.innovation_scratch);
            self.innovation_known = true;
        }
    }

    /// Writes `steps` rows of forecast, starting right after the history.
    fn extrapolate(
        &mut self,
        steps: usize,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let n = self.history.channels();
        check_outputs(mean, variance, steps * n)?;
        let have = self.history.len();
        if have < self.needed() {
            return Err(PredictError::NotEnoughHistory {
                predictor: self.name(),
                needed: self.needed(),
                have,
            });
        }
        // Steps already taken past the newest real sample by provisional ones.
        let taken = self.history.provisional_tail() as f64;
        self.line_last.copy_from_slice(self.history.row(have - 1));
        if self.order == Order::Line {
            self.line_previous
                .copy_from_slice(self.history.row(have - 2));
        }
        for step in 0..steps {
            let factor = self.order.variance_factor(taken + (step + 1) as f64);
            for c in 0..n {
                let last = self.line_last[c];
                let next = match self.order {
                    Order::Hold => last,
                    // One step at a time, exactly as repeated `predict_next`
                    // calls extend the history, so both agree bit for bit.
                    Order::Line => last + (last - self.line_previous[c]),
                };
                self.line_previous[c] = last;
                self.line_last[c] = next;
                mean[step * n + c] = next;
                variance[step * n + c] = if self.innovation_known {
                    self.innovation[c] * factor
                } else {
                    f64::INFINITY
                };
            }
        }
        Ok(())
    }

    fn predict_next(
        &mut self,
        seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        self.history.check_next(seq)?;
        self.extrapolate(1, mean, variance)?;
        let n = self.history.channels();
        self.history.push(seq, &mean[..n], true);
        Ok(())
    }

    fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.history.check_values(seq, values)?;
        self.history.correct(seq, values)?;
        self.refresh_innovation();
        Ok(())
    }
}

macro_rules! extrapolating_predictor {
    ($(#[$doc:meta])* $name:ident, $order:expr, $id:expr) => {
        $(#[$doc])*
        #[derive(Debug, Clone)]
        pub struct $name(Extrapolation);

        impl $name {
            /// A predictor for `channels` channels whose innovation variance
            /// is the mean square of the newest `residual_window` residuals
            /// between real samples.
            pub fn new(channels: usize, residual_window: usize) -> Result<Self, BuildError> {
                Extrapolation::new($order, channels, residual_window).map($name)
            }
        }

        impl Predictor for $name {
            fn id(&self) -> PredictorId {
                $id
            }

            fn channels(&self) -> usize {
                self.0.history.channels()
            }

            fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
                self.0.observe(seq, values)
            }

            fn predict_next(
                &mut self,
                seq: u64,
                mean: &mut [f64],
                variance: &mut [f64],
            ) -> Result<(), PredictError> {
                self.0.predict_next(seq, mean, variance)
            }

            fn forecast(
                &mut self,
                steps: usize,
                mean: &mut [f64],
                variance: &mut [f64],
            ) -> Result<(), PredictError> {
                self.0.extrapolate(steps, mean, variance)
            }

            fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
                self.0.correct(seq, values)
            }

            fn reset(&mut self) {
                self.0.history.clear();
                self.0.innovation_known = false;
            }
        }
    };
}

extrapolating_predictor!(
    /// Zero-order hold: every future sample equals the newest one.
    ///
    /// Variance of the `k`-step prediction (`k` counted from the newest real
    /// sample): `k σ²`, the random walk the hold is optimal for, with `σ²`
    /// per channel the mean squared first difference of recent real
    /// samples; infinite until two real samples have been seen.
    ZeroOrderHold,
    Order::Hold,
    PredictorId::Zoh
);

extrapolating_predictor!(
    /// Linear extrapolation: `x̂(n + k) = x(n) + k (x(n) − x(n−1))`.
    ///
    /// Variance of the `k`-step prediction (`k` counted from the newest real
    /// sample): `σ² k(k+1)(2k+1)/6`, the integrated random walk the line is
    /// optimal for, with `σ²` per channel the mean squared second difference
    /// of recent real samples; infinite until three real samples have been seen.
    LinearExtrapolation,
    Order::Line,
    PredictorId::Linear
);
