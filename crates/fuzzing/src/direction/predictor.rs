//! A predictor whose outputs the fuzzer writes: a linear extrapolation
//! with, call by call, a value or a variance replaced (NaN, infinite, huge)
//! or the call failing, which stands in for any broken model.

use arbitrary::Arbitrary;
use tactile_predictor::{LinearExtrapolation, PredictError, Predictor, ZeroOrderHold};
use tactile_signal::PredictorId;

/// What one prediction call does to the extrapolation's output.
#[derive(Debug, Clone, Copy, Arbitrary)]
pub(super) enum Perturb {
    Pass,
    Mean { channel: u8, value: f64 },
    Variance { channel: u8, value: f64 },
    Fail,
}

/// Which predictor the direction substitutes with.
#[derive(Debug, Clone, Arbitrary)]
pub(super) enum Choice {
    Hold,
    Linear,
    Scripted(Vec<Perturb>),
}

impl Choice {
    pub(super) fn build(&self, channels: usize) -> Box<dyn Predictor> {
        match self {
            Choice::Hold => Box::new(ZeroOrderHold::new(channels, 32).expect("hold")),
            Choice::Linear => Box::new(linear(channels)),
            Choice::Scripted(script) => Box::new(Scripted {
                inner: linear(channels),
                script: script.clone(),
                next: 0,
            }),
        }
    }
}

fn linear(channels: usize) -> LinearExtrapolation {
    LinearExtrapolation::new(channels, 32).expect("linear extrapolation")
}

struct Scripted {
    inner: LinearExtrapolation,
    script: Vec<Perturb>,
    next: usize,
}

impl Scripted {
    /// The next step of the script, cycling; `Pass` when there is none.
    fn step(&mut self) -> Perturb {
        if self.script.is_empty() {
            return Perturb::Pass;
        }
        let p = self.script[self.next % self.script.len()];
        self.next = self.next.wrapping_add(1);
        p
    }

    /// Applies `p` to row-major output of `rows` rows.
    fn apply(&self, p: Perturb, rows: usize, mean: &mut [f64], variance: &mut [f64]) {
        let n = self.inner.channels() * rows;
        match p {
            Perturb::Mean { channel, value } => mean[channel as usize % n] = value,
            Perturb::Variance { channel, value } => variance[channel as usize % n] = value,
            Perturb::Pass | Perturb::Fail => {}
        }
    }
}

fn refused() -> PredictError {
    PredictError::NotEnoughHistory {
        predictor: "scripted",
        needed: 1,
        have: 0,
    }
}

impl Predictor for Scripted {
    fn id(&self) -> PredictorId {
        PredictorId::Fc
    }
    fn channels(&self) -> usize {
        self.inner.channels()
    }
    fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.inner.observe(seq, values)
    }
    fn predict_next(
        &mut self,
        seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let p = self.step();
        if let Perturb::Fail = p {
            return Err(refused());
        }
        self.inner.predict_next(seq, mean, variance)?;
        self.apply(p, 1, mean, variance);
        Ok(())
    }
    fn forecast(
        &mut self,
        steps: usize,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let p = self.step();
        if let Perturb::Fail = p {
            return Err(refused());
        }
        self.inner.forecast(steps, mean, variance)?;
        if steps > 0 {
            self.apply(p, steps, mean, variance);
        }
        Ok(())
    }
    fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.inner.correct(seq, values)
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
}
