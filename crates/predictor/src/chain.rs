use serde::{Deserialize, Serialize};
use tactile_signal::PredictorId;

use crate::error::{BuildError, PredictError};
use crate::history::{History, check_outputs, check_sample};
use crate::predict::{OutputRejections, Predictor, check_prediction};
use crate::select::{OnlineScores, Selection};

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

    /// The bound of channel `c`.
    fn at(&self, c: usize) -> f64 {
        match self {
            VarianceBound::Scalar(b) => *b,
            VarianceBound::PerChannel(b) => b[c],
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
    /// With an online selection: the members' scores (see [`crate::select`]).
    select: Option<OnlineScores>,
    rule: Selection,
    /// `inverse-error`: a channel's members and weights.
    weights: Vec<(usize, f64)>,
    /// Every member's output of the latest call, `[members × len]`, and whether it has one.
    all_mean: Vec<f64>,
    all_variance: Vec<f64>,
    predicted: Vec<bool>,
    /// The member each channel's latest value came from.
    channel_source: Vec<usize>,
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
            select: None,
            rule: Selection::First,
            weights: Vec::new(),
            all_mean: Vec::new(),
            all_variance: Vec::new(),
            predicted: Vec::new(),
            channel_source: vec![0; channels],
        })
    }

    /// Chooses among the members by `select` ([`crate::select`]): with
    /// [`Selection::First`] the chain is unchanged; otherwise every member
    /// predicts every miss and each channel is published by the online
    /// rule, its scores' `half_life` in scored substitutes (finite, >= 1).
    pub fn with_selection(
        mut self,
        select: Selection,
        half_life: f64,
    ) -> Result<FallbackChain, BuildError> {
        if select == Selection::First {
            return Ok(self);
        }
        if !(half_life.is_finite() && half_life >= 1.0) {
            return Err(BuildError::Config {
                field: "half-life".into(),
                message: format!(
                    "must be a finite number >= 1 (scored substitutes), got {half_life}"
                ),
            });
        }
        let members = self.members.len();
        let scores = OnlineScores::new(members, self.channels, half_life);
        self.select = Some(if select == Selection::Stacked {
            if members < 2 {
                return Err(BuildError::Config {
                    field: "select".into(),
                    message: "\"stacked\" combines the members about the last one: \
                              it needs at least two members"
                        .into(),
                });
            }
            scores.stacked()
        } else {
            scores
        });
        self.rule = select;
        self.all_mean = vec![0.0; members * self.channels];
        self.all_variance = vec![0.0; members * self.channels];
        self.predicted = vec![false; members];
        Ok(self)
    }

    /// The member each channel's latest prediction came from (indices into
    /// [`members`](FallbackChain::members)); with `select = "first"` all the same.
    pub fn channel_sources(&self) -> &[usize] {
        &self.channel_source
    }

    /// With an online selection, member `member`'s recent mean squared
    /// error on `channel` and the substitutes scored; `None` otherwise.
    pub fn online_error(&self, member: usize, channel: usize) -> Option<(f64, u64)> {
        self.select
            .as_ref()
            .map(|s| (s.error(member, channel), s.scored(member, channel)))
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

impl FallbackChain {
    /// A member that could not predict (not enough history yet, most
    /// often) is given the published prediction as its sample `seq`, so its
    /// history stays in step with the stream instead of restarting at
    /// the next real sample; a stream that misses every few samples would
    /// otherwise never let it fill its window. It holds that value as
    /// real: a late correction of `seq` does not reach it.
    fn feed_failed(&mut self, seq: u64, published: bool, mean: &[f64]) {
        for i in 0..self.members.len() {
            if std::mem::take(&mut self.failed[i]) {
                let fed = published && self.members[i].observe(seq, mean).is_ok();
                self.stale[i] = !fed;
            }
        }
    }

    fn predict_selected(
        &mut self,
        seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        self.run_selected(Some(seq), 1, mean, variance)?;
        self.ledger.push(seq, &[], true);
        Ok(())
    }

    /// An online selection: every member predicts (`seq`: the next sample,
    /// its predictions kept for scoring) or forecasts `steps`, then each
    /// channel takes what [`crate::select`]'s rule makes of them.
    fn run_selected(
        &mut self,
        seq: Option<u64>,
        steps: usize,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        // Taken out for the call, so that the members and the scores borrow apart.
        let Some(mut scores) = self.select.take() else {
            return Err(PredictError::NotEnoughHistory {
                predictor: "fallback chain",
                needed: 1,
                have: 0,
            });
        };
        let result = self.run_with_scores(&mut scores, seq, steps, mean, variance);
        self.select = Some(scores);
        result
    }

    fn run_with_scores(
        &mut self,
        scores: &mut OnlineScores,
        seq: Option<u64>,
        steps: usize,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let (n, count) = (self.channels, self.members.len());
        let len = steps * n;
        if self.all_mean.len() < count * len {
            self.all_mean.resize(count * len, 0.0);
            self.all_variance.resize(count * len, 0.0);
        }
        if let Some(seq) = seq {
            scores.begin(seq);
        }
        let mut last_error = None;
        for i in 0..count {
            self.predicted[i] = false;
            if self.stale[i] {
                continue;
            }
            let m = &mut self.all_mean[i * len..(i + 1) * len];
            let v = &mut self.all_variance[i * len..(i + 1) * len];
            let result = match seq {
                Some(seq) => self.members[i].predict_next(seq, m, v),
                None => self.members[i].forecast(steps, m, v),
            }
            .and_then(|()| Self::check_member_output(&mut self.rejections, m, v));
            match result {
                Ok(()) => {
                    self.predicted[i] = true;
                    if let Some(seq) = seq {
                        scores.record(seq, i, m);
                    }
                }
                Err(e) if Self::member_cannot_predict(&e) => {
                    self.failed[i] = seq.is_some();
                    last_error = Some(e);
                }
                Err(e) => return Err(e),
            }
        }
        let Some(last) = (0..count).rev().find(|&i| self.predicted[i]) else {
            if let Some(seq) = seq {
                self.feed_failed(seq, false, &[]);
            }
            return Err(last_error.unwrap_or(PredictError::NotEnoughHistory {
                predictor: "fallback chain",
                needed: 1,
                have: 0,
            }));
        };
        let mut worst = 0.0_f64;
        for c in 0..n {
            let bound = self.bound.at(c);
            let passes = |i: usize| {
                (0..steps).all(|r| self.all_variance[i * len + r * n + c] / bound <= 1.0)
            };
            let candidates = (0..count).filter(|&i| self.predicted[i] && passes(i));
            // `stacked`: only with every member's prediction, as it was
            // fitted, and only where the combination stays finite.
            if let Some(stack) = scores
                .stack()
                .filter(|_| candidates.clone().count() == count)
            {
                let best = scores.best(c, candidates.clone()).unwrap_or(last);
                let mut ratio = 0.0_f64;
                for r in 0..steps {
                    let at = |i: usize| i * len + r * n + c;
                    let mu = stack.combine(c, |i| self.all_mean[at(i)]);
                    let var = self.all_variance[at(best)] + (mu - self.all_mean[at(best)]).powi(2);
                    mean[r * n + c] = mu;
                    variance[r * n + c] = var;
                    ratio = ratio.max(var / bound);
                }
                if ratio.is_finite() {
                    worst = worst.max(ratio);
                    self.channel_source[c] = best;
                    continue;
                }
            }
            if self.rule == Selection::InverseError {
                scores.weights(c, candidates.clone(), &mut self.weights);
            } else {
                self.weights.clear();
            }
            if self.weights.is_empty() {
                let chosen = scores.best(c, candidates).unwrap_or(last);
                self.weights.push((chosen, 1.0));
            }
            for r in 0..steps {
                let at = |i: usize| i * len + r * n + c;
                let mu: f64 = self
                    .weights
                    .iter()
                    .map(|&(i, w)| w * self.all_mean[at(i)])
                    .sum();
                let var: f64 = self
                    .weights
                    .iter()
                    .map(|&(i, w)| {
                        w * (self.all_variance[at(i)] + (self.all_mean[at(i)] - mu).powi(2))
                    })
                    .sum();
                mean[r * n + c] = mu;
                variance[r * n + c] = var;
                worst = worst.max(var / bound);
            }
            let heaviest = self.weights.iter().max_by(|a, b| a.1.total_cmp(&b.1));
            self.channel_source[c] = heaviest.map_or(last, |&(i, _)| i);
        }
        // The wire carries one predictor per sample: the member most channels came from.
        let votes = |i: usize| self.channel_source.iter().filter(|&&s| s == i).count();
        let majority = (0..count)
            .max_by_key(|&i| (votes(i), std::cmp::Reverse(i)))
            .unwrap_or(last);
        self.last_source = majority;
        self.last_ratio = worst;
        if let Some(seq) = seq {
            self.feed_failed(seq, true, &mean[..n]);
        }
        Ok(())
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
        if self.select.is_some() {
            return self.predict_selected(seq, mean, variance);
        }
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
        self.feed_failed(seq, chosen.is_some(), &mean[..n]);
        match chosen {
            Some((i, ratio)) => {
                self.ledger.push(seq, &[], true);
                self.last_source = i;
                self.last_ratio = ratio;
                self.channel_source.fill(i);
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
        if self.select.is_some() {
            return self.run_selected(None, steps, mean, variance);
        }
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
        if let Some(scores) = &mut self.select {
            scores.score(seq, values);
        }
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

    fn flush(&mut self) {
        for member in &mut self.members {
            member.flush();
        }
    }

    fn late_predictions(&self) -> u64 {
        self.members.iter().map(|m| m.late_predictions()).sum()
    }

    fn reset(&mut self) {
        self.ledger.clear();
        for member in &mut self.members {
            member.reset();
        }
        self.stale.iter_mut().for_each(|s| *s = false);
        if let Some(scores) = &mut self.select {
            // The members' errors stay: they say how good each is on this stream.
            scores.forget_pending();
        }
        self.last_source = 0;
        self.last_ratio = 0.0;
    }
}
