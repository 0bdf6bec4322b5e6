use serde::{Deserialize, Serialize};
use tactile_signal::PredictorId;

use crate::error::{BuildError, PredictError};
use crate::history::{History, check_outputs, check_sample};
use crate::predict::{OutputRejections, Predictor, check_prediction};

/// The uncertainty gate's bound on the predictive variance.
///
/// A member's prediction passes when `variance[c] / bound[c] <= 1` for every
/// channel `c` (and every step of a forecast); a NaN variance never passes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum VarianceBound {
    /// The same bound for every channel, in squared channel units.
    Scalar(f64),
    /// One bound per channel in schema order, in squared channel units.
    PerChannel(Vec<f64>),
}

impl VarianceBound {
    fn check(&self, channels: usize) -> Result<(), BuildError> {
        let invalid = |field: String, message: &str| BuildError::Config {
            field,
            message: message.into(),
        };
        match self {
            VarianceBound::Scalar(b) if !(b.is_finite() && *b > 0.0) => Err(invalid(
                "variance-bound".into(),
                "must be a finite number > 0",
            )),
            VarianceBound::PerChannel(b) if b.len() != channels => Err(BuildError::Config {
                field: "variance-bound".into(),
                message: format!(
                    "has {} entries, the schema has {channels} channels",
                    b.len()
                ),
            }),
            VarianceBound::PerChannel(b) => {
                match b.iter().position(|b| !(b.is_finite() && *b > 0.0)) {
                    Some(i) => Err(invalid(
                        format!("variance-bound[{i}]"),
                        "must be a finite number > 0",
                    )),
                    None => Ok(()),
                }
            }
            VarianceBound::Scalar(_) => Ok(()),
        }
    }

    /// The largest `variance[c] / bound[c]` over the rows of `variance`
    /// (`channels` values each); NaN maps to infinity.
    pub fn ratio(&self, variance: &[f64], channels: usize) -> f64 {
        let mut worst = 0.0_f64;
        for (i, &v) in variance.iter().enumerate() {
            let bound = match self {
                VarianceBound::Scalar(b) => *b,
                VarianceBound::PerChannel(b) => b[i % channels],
            };
            let r = v / bound;
            worst = if r.is_nan() {
                f64::INFINITY
            } else {
                worst.max(r)
            };
        }
        worst
    }
}

/// Members in order of preference behind an uncertainty gate, itself a [`Predictor`].
///
/// Every member sees every observation and correction and keeps its own
/// provisional predictions, so each stays what it would be alone. A
/// prediction comes from the first member whose variance passes the gate
/// ([`VarianceBound`]) and that has enough history; the last member's is
/// used when none passes. [`last_source`](FallbackChain::last_source) and
/// [`id`](Predictor::id) name the member that produced the latest
/// prediction, [`last_ratio`](FallbackChain::last_ratio) its gate ratio.
pub struct FallbackChain {
    members: Vec<Box<dyn Predictor>>,
    bound: VarianceBound,
    channels: usize,
    /// Sequence numbers and provisional flags (no values) to refuse bad calls
    /// before any member changes.
    ledger: History,
    /// Members whose history fell out of step (a failed prediction); they
    /// restart from the next real sample.
    stale: Vec<bool>,
    /// Members that could not predict in the current `predict_next`.
    failed: Vec<bool>,
    scratch_mean: Vec<f64>,
    scratch_variance: Vec<f64>,
    last_source: usize,
    last_ratio: f64,
    /// Member predictions refused for a non-finite output.
    rejections: OutputRejections,
}

impl std::fmt::Debug for FallbackChain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FallbackChain")
            .field(
                "members",
                &self.members.iter().map(|m| m.id()).collect::<Vec<_>>(),
            )
            .field("bound", &self.bound)
            .field("last_source", &self.last_source())
            .finish()
    }
}

/// Corrections the chain can still route to its members: a provisional flag is
/// one byte per sample, so a long memory is cheap.
const LEDGER_CAPACITY: usize = 1 << 16;

impl FallbackChain {
    /// A chain over `members` (at least one, all with the same channel count).
    pub fn new(
        members: Vec<Box<dyn Predictor>>,
        bound: VarianceBound,
    ) -> Result<FallbackChain, BuildError> {
        let Some(first) = members.first() else {
            return Err(BuildError::Config {
                field: "members".into(),
                message: "a fallback chain needs at least one member".into(),
            });
        };
        let channels = first.channels();
        if let Some(i) = members.iter().position(|m| m.channels() != channels) {
            return Err(BuildError::Config {
                field: format!("members[{i}]"),
                message: format!(
                    "predicts {} channels, members[0] predicts {channels}",
                    members[i].channels()
                ),
            });
        }
        bound.check(channels)?;
        let stale = vec![false; members.len()];
        let failed = stale.clone();
        Ok(FallbackChain {
            members,
            bound,
            channels,
            ledger: History::new(0, LEDGER_CAPACITY),
            stale,
            failed,
            scratch_mean: vec![0.0; channels],
            scratch_variance: vec![0.0; channels],
            last_source: 0,
            last_ratio: 0.0,
            rejections: OutputRejections::default(),
        })
    }

    /// The member that produced the latest prediction or forecast (the first
    /// member before any).
    pub fn last_source(&self) -> PredictorId {
        self.members[self.last_source].id()
    }

    /// Index in the chain of the member that produced the latest prediction.
    pub fn last_source_index(&self) -> usize {
        self.last_source
    }

    /// The gate ratio (largest variance / bound) of the latest prediction;
    /// above 1 means no member passed the gate.
    pub fn last_ratio(&self) -> f64 {
        self.last_ratio
    }

    /// The members, in order of preference.
    pub fn members(&self) -> &[Box<dyn Predictor>] {
        &self.members
    }

    fn check_values(&self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        check_sample(self.channels, seq, values)
    }

    /// Whether an error means the member cannot predict yet or right now, as
    /// opposed to a bad call that every member would refuse.
    fn member_cannot_predict(error: &PredictError) -> bool {
        matches!(
            error,
            PredictError::NotEnoughHistory { .. }
                | PredictError::Inference { .. }
                | PredictError::Gp(_)
                | PredictError::NonFiniteOutput { .. }
        )
    }

    /// Refuses a member's output that is not finite (counted), so that the
    /// chain falls through to the next member instead of publishing it.
    fn check_member_output(
        rejections: &mut OutputRejections,
        mean: &[f64],
        variance: &[f64],
    ) -> Result<(), PredictError> {
        let checked = check_prediction(mean, variance);
        if let Err(PredictError::NonFiniteOutput { output, .. }) = checked {
            if output == "mean" {
                rejections.non_finite_mean += 1;
            } else {
                rejections.non_finite_variance += 1;
            }
        }
        checked
    }
}

impl Predictor for FallbackChain {
    fn id(&self) -> PredictorId {
        self.last_source()
    }

    fn channels(&self) -> usize {
        self.channels
    }

    fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.check_values(seq, values)?;
        self.ledger.check_next(seq)?;
        self.ledger.push(seq, &[], false);
        for (member, stale) in self.members.iter_mut().zip(&mut self.stale) {
            if *stale {
                member.reset();
                *stale = false;
            }
            if member.observe(seq, values).is_err() {
                *stale = true;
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
        let n = self.channels;
        check_outputs(mean, variance, n)?;
        self.ledger.check_next(seq)?;
        let mut chosen: Option<(usize, f64)> = None;
        let mut last_error = None;
        let count = self.members.len();
        for i in 0..count {
            if self.stale[i] {
                continue;
            }
            let (m, v) = (&mut self.scratch_mean, &mut self.scratch_variance);
            let predicted = self.members[i]
                .predict_next(seq, m, v)
                .and_then(|()| Self::check_member_output(&mut self.rejections, &m[..n], &v[..n]));
            match predicted {
                Ok(()) => {
                    let ratio = self.bound.ratio(&v[..n], n);
                    let take = match chosen {
                        None => true,
                        // Keep the first member that passes; until one does,
                        // the latest that predicted (the chain's last resort).
                        Some((_, r)) => r > 1.0,
                    };
                    if take {
                        mean[..n].copy_from_slice(&m[..n]);
                        variance[..n].copy_from_slice(&v[..n]);
                        chosen = Some((i, ratio));
                    }
                }
                Err(e) if Self::member_cannot_predict(&e) => {
                    self.failed[i] = true;
                    last_error = Some(e);
                }
                Err(e) => return Err(e),
            }
        }
        // A member that could not predict (not enough history yet, most
        // often) is given the chosen prediction as its sample `seq`, so its
        // history stays in step with the stream instead of restarting at
        // the next real sample; a stream that misses every few samples would
        // otherwise never let it fill its window. It holds that value as
        // real: a late correction of `seq` does not reach it.
        for i in 0..count {
            if std::mem::take(&mut self.failed[i]) {
                let fed = chosen.is_some() && self.members[i].observe(seq, &mean[..n]).is_ok();
                self.stale[i] = !fed;
            }
        }
        match chosen {
            Some((i, ratio)) => {
                self.ledger.push(seq, &[], true);
                self.last_source = i;
                self.last_ratio = ratio;
                Ok(())
            }
            None => Err(last_error.unwrap_or(PredictError::NotEnoughHistory {
                predictor: "fallback chain",
                needed: 1,
                have: 0,
            })),
        }
    }

    fn forecast(
        &mut self,
        steps: usize,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let len = steps * self.channels;
        check_outputs(mean, variance, len)?;
        if self.scratch_mean.len() < len {
            self.scratch_mean.resize(len, 0.0);
            self.scratch_variance.resize(len, 0.0);
        }
        let mut chosen: Option<(usize, f64)> = None;
        let mut last_error = None;
        for i in 0..self.members.len() {
            if self.stale[i] {
                continue;
            }
            let (m, v) = (&mut self.scratch_mean, &mut self.scratch_variance);
            let predicted = self.members[i].forecast(steps, m, v).and_then(|()| {
                Self::check_member_output(&mut self.rejections, &m[..len], &v[..len])
            });
            match predicted {
                Ok(()) => {
                    let ratio = self.bound.ratio(&v[..len], self.channels);
                    mean[..len].copy_from_slice(&m[..len]);
                    variance[..len].copy_from_slice(&v[..len]);
                    chosen = Some((i, ratio));
                    if ratio <= 1.0 {
                        break;
                    }
                }
                Err(e) if Self::member_cannot_predict(&e) => last_error = Some(e),
                Err(e) => return Err(e),
            }
        }
        match chosen {
            Some((i, ratio)) => {
                self.last_source = i;
                self.last_ratio = ratio;
                Ok(())
            }
            None => Err(last_error.unwrap_or(PredictError::NotEnoughHistory {
                predictor: "fallback chain",
                needed: 1,
                have: 0,
            })),
        }
    }

    fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.check_values(seq, values)?;
        self.ledger.correct(seq, &[])?;
        for (member, stale) in self.members.iter_mut().zip(&mut self.stale) {
            match member.correct(seq, values) {
                // The member was fed the chain's prediction for `seq` as real.
                Ok(()) | Err(PredictError::NotProvisional { .. }) => {}
                Err(_) => *stale = true,
            }
        }
        Ok(())
    }

    fn prepare(&mut self) -> Result<(), PredictError> {
        // Every member the next prediction may fall through to; a member
        // that cannot prepare fails (and is counted) at the prediction.
        for (member, stale) in self.members.iter_mut().zip(&self.stale) {
            if !*stale {
                let _ = member.prepare();
            }
        }
        Ok(())
    }

    fn output_rejections(&self) -> OutputRejections {
        self.members
            .iter()
            .fold(self.rejections, |sum, m| sum.plus(m.output_rejections()))
    }

    fn reset(&mut self) {
        self.ledger.clear();
        for member in &mut self.members {
            member.reset();
        }
        self.stale.iter_mut().for_each(|s| *s = false);
        self.last_source = 0;
        self.last_ratio = 0.0;
    }
}
