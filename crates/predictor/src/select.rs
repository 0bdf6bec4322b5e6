//! Per-channel online selection among a chain's members, from late truths.
//!
//! Every member predicts every missed sample (the chain runs them all, so
//! each keeps its own provisional history), and the chain keeps each
//! member's prediction of a missed sample until the true sample arrives
//! late. Then, per member `m` and channel `c`, the squared error updates an
//! exponentially weighted mean
//!
//! ```text
//! E[m, c] <- E[m, c] + alpha * ((mean[m, c] - truth[c])^2 - E[m, c]),
//! alpha = 1 - 2^(-1 / half_life)
//! ```
//!
//! (the first error sets `E`), so a score halves its memory every
//! `half_life` scored substitutes. For each channel the candidates are the
//! members that predicted the sample and whose variance for that channel
//! passes the gate; if none passes, the last member that predicted is used,
//! as in the chain. Two rules ([`Selection`]):
//!
//! - `lowest-error`: publish the candidate with the lowest `E[m, c]`; a
//!   member not yet scored ranks after every scored one, and ties keep the
//!   chain's order, so before any truth has arrived the chain behaves as
//!   `select = "first"` would per channel.
//! - `inverse-error`: publish the inverse-error weighted mean of the scored
//!   candidates within a factor [`WEIGHT_RATIO`] of the best one's error,
//!
//!   ```text
//!   K = { m : E[m, c] <= WEIGHT_RATIO * E_best },   w_m = (E_best / E[m, c]) / sum_K (E_best / E[k, c])
//!   mean = sum_K w_m mean_m,   variance = sum_K w_m (variance_m + (mean_m - mean)^2)
//!   ```
//!
//!   (the variance is the mixture's, so disagreement between the members
//!   shows in it). With uncorrelated errors of variances `E_m`, weights
//!   `1 / E_m` give the least-variance unbiased combination; the members'
//!   errors are correlated, so the far worse ones (a hold beside a network)
//!   are left out rather than given a small weight. Until a candidate is
//!   scored, the `lowest-error` rule applies.
//!
//! - `stacked`: publish an affine combination of the members fitted online
//!   to the late truths, toward the `lowest-error` member ([`crate::stack`]).
//!
//! Greedy rules, not a bandit: every member is scored on every miss whether
//! published or not (full information), so there is nothing to explore.
//!
//! Truths older than [`PENDING`] missed samples are not scored (the slot is
//! reused), and a truth for a sample no member predicted scores nothing.

use serde::{Deserialize, Serialize};

use crate::stack::Stack;

/// How a chain chooses among its members' predictions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Selection {
    /// The first member that passes the gate, for every channel.
    #[default]
    First,
    /// Per channel, the member with the lowest recent error against the
    /// late truths.
    LowestError,
    /// Per channel, the inverse-error weighted mean of the members within
    /// [`WEIGHT_RATIO`] of the lowest recent error.
    InverseError,
    /// Per channel, the members' affine combination fitted online to the
    /// late truths, pulled toward the lowest recent error ([`crate::stack`]).
    Stacked,
}

/// `inverse-error`: a member whose recent mean squared error exceeds this
/// multiple of the best member's is left out of a channel's mean.
pub const WEIGHT_RATIO: f64 = 2.0;

/// Missed samples whose member predictions wait for their late truth.
pub const PENDING: usize = 4096;

/// The scores and the predictions waiting for their truths.
#[derive(Debug, Clone)]
pub(crate) struct OnlineScores {
    members: usize,
    channels: usize,
    alpha: f64,
    /// `[members × channels]`: the weighted mean squared error; NaN until scored.
    error: Vec<f64>,
    /// `[members × channels]`: substitutes scored.
    scored: Vec<u64>,
    /// Per slot, the sequence whose predictions it holds (`u64::MAX`: none).
    seqs: Vec<u64>,
    /// `[PENDING × members × channels]`.
    means: Vec<f64>,
    /// `[PENDING × members]`: whether that member predicted the slot's sample.
    valid: Vec<bool>,
    /// `stacked`: the fitted combination.
    stack: Option<Stack>,
}

impl OnlineScores {
    /// `half_life` (scored substitutes) must be finite and >= 1; the chain checks it.
    pub(crate) fn new(members: usize, channels: usize, half_life: f64) -> OnlineScores {
        OnlineScores {
            members,
            channels,
            alpha: 1.0 - 0.5_f64.powf(1.0 / half_life),
            error: vec![f64::NAN; members * channels],
            scored: vec![0; members * channels],
            seqs: vec![u64::MAX; PENDING],
            means: vec![0.0; PENDING * members * channels],
            valid: vec![false; PENDING * members],
            stack: None,
        }
    }

    /// With a [`Stack`] fitted from the scored substitutes (`members >= 2`).
    pub(crate) fn stacked(mut self) -> OnlineScores {
        self.stack = Some(Stack::new(self.members, self.channels));
        self
    }

    /// `stacked`: the combination, once fitted.
    pub(crate) fn stack(&self) -> Option<&Stack> {
        self.stack.as_ref().filter(|s| s.ready())
    }

    fn slot(seq: u64) -> usize {
        (seq % PENDING as u64) as usize
    }

    /// Starts holding the predictions of sample `seq` (forgetting the slot's older sample).
    pub(crate) fn begin(&mut self, seq: u64) {
        let s = Self::slot(seq);
        self.seqs[s] = seq;
        self.valid[s * self.members..(s + 1) * self.members].fill(false);
    }

    /// Member `member` predicted `mean` for the sample last passed to [`begin`](Self::begin).
    pub(crate) fn record(&mut self, seq: u64, member: usize, mean: &[f64]) {
        let s = Self::slot(seq);
        let at = (s * self.members + member) * self.channels;
        self.means[at..at + self.channels].copy_from_slice(&mean[..self.channels]);
        self.valid[s * self.members + member] = true;
    }

    /// Drops every prediction waiting for its truth (the stream restarts).
    pub(crate) fn forget_pending(&mut self) {
        self.seqs.fill(u64::MAX);
    }

    /// The truth of `seq` arrived: score every member that predicted it.
    pub(crate) fn score(&mut self, seq: u64, truth: &[f64]) {
        let s = Self::slot(seq);
        if self.seqs[s] != seq {
            return;
        }
        self.seqs[s] = u64::MAX;
        for m in 0..self.members {
            if !self.valid[s * self.members + m] {
                continue;
            }
            let at = (s * self.members + m) * self.channels;
            for (c, truth) in truth[..self.channels].iter().enumerate() {
                let e = (self.means[at + c] - truth).powi(2);
                let i = m * self.channels + c;
                let old = self.error[i];
                self.error[i] = if old.is_nan() {
                    e
                } else {
                    old + self.alpha * (e - old)
                };
                self.scored[i] += 1;
            }
        }
        // Taken out for the update, so that it can read the scores beside it.
        let every = (0..self.members).all(|m| self.valid[s * self.members + m]);
        if let Some(mut stack) = self.stack.take() {
            if every {
                let at = s * self.members * self.channels;
                let means = &self.means[at..at + self.members * self.channels];
                stack.update(means, truth, |c| {
                    self.best(c, 0..self.members).unwrap_or(self.members - 1)
                });
            }
            self.stack = Some(stack);
        }
    }

    /// The weighted mean squared error of `member` on `channel`; NaN until scored.
    pub(crate) fn error(&self, member: usize, channel: usize) -> f64 {
        self.error[member * self.channels + channel]
    }

    /// Substitutes of `member` scored on `channel`.
    pub(crate) fn scored(&self, member: usize, channel: usize) -> u64 {
        self.scored[member * self.channels + channel]
    }

    /// Among `candidates` (in chain order), the member with the lowest error
    /// on `channel`, unscored last, ties to the earlier.
    pub(crate) fn best(
        &self,
        channel: usize,
        candidates: impl Iterator<Item = usize>,
    ) -> Option<usize> {
        let rank = |m: usize| {
            let e = self.error(m, channel);
            if e.is_nan() { f64::INFINITY } else { e }
        };
        let mut best: Option<(usize, f64)> = None;
        for m in candidates {
            let r = rank(m);
            if best.is_none_or(|(_, b)| r < b) {
                best = Some((m, r));
            }
        }
        best.map(|(m, _)| m)
    }

    /// `inverse-error`: fills `out` with the members among `candidates`
    /// that join channel `channel`'s mean and their weights (summing to
    /// one); empty while no candidate is scored. Every weight is finite:
    /// they are ratios `E_best / E_m <= 1`, and a best error of zero keeps
    /// only the exact members.
    pub(crate) fn weights(
        &self,
        channel: usize,
        candidates: impl Iterator<Item = usize> + Clone,
        out: &mut Vec<(usize, f64)>,
    ) {
        out.clear();
        let scored = |m: &usize| self.error(*m, channel).is_finite();
        let Some(best) = candidates
            .clone()
            .filter(scored)
            .map(|m| self.error(m, channel))
            .min_by(f64::total_cmp)
        else {
            return;
        };
        for m in candidates.filter(scored) {
            let e = self.error(m, channel);
            let w = if best == 0.0 {
                if e == 0.0 { 1.0 } else { 0.0 }
            } else if e <= WEIGHT_RATIO * best {
                best / e
            } else {
                0.0
            };
            if w > 0.0 {
                out.push((m, w));
            }
        }
        let total: f64 = out.iter().map(|(_, w)| w).sum();
        out.iter_mut().for_each(|(_, w)| *w /= total);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_member_with_the_lower_recent_error_wins_each_channel() {
        let mut s = OnlineScores::new(2, 2, 4.0);
        assert_eq!(s.best(0, 0..2), Some(0), "unscored: chain order");
        for seq in 0..50 {
            s.begin(seq);
            s.record(seq, 0, &[1.0, 0.0]);
            s.record(seq, 1, &[0.0, 1.0]);
            s.score(seq, &[0.0, 0.0]);
        }
        assert_eq!(s.best(0, 0..2), Some(1));
        assert_eq!(s.best(1, 0..2), Some(0));
        assert_eq!(s.scored(0, 0), 50);
        // The half-life: after 4 exact predictions member 0's error on channel 0 halves.
        for seq in 50..54 {
            s.begin(seq);
            s.record(seq, 0, &[0.0, 0.0]);
            s.score(seq, &[0.0, 0.0]);
        }
        assert!((s.error(0, 0) - 0.5).abs() < 1e-12, "{}", s.error(0, 0));
    }

    #[test]
    fn a_truth_scores_only_its_own_slot_and_only_once() {
        let mut s = OnlineScores::new(1, 1, 10.0);
        s.begin(7);
        s.record(7, 0, &[2.0]);
        s.score(7 + PENDING as u64, &[0.0]); // same slot, another sample
        assert!(s.error(0, 0).is_nan());
        s.score(7, &[0.0]);
        s.score(7, &[100.0]); // a duplicate truth
        assert_eq!(s.error(0, 0), 4.0);
        assert_eq!(s.scored(0, 0), 1);
    }

    #[test]
    fn inverse_error_weights_the_members_near_the_best_and_leaves_out_the_rest() {
        let mut s = OnlineScores::new(3, 1, 1.0);
        let mut out = Vec::new();
        s.weights(0, 0..3, &mut out);
        assert!(out.is_empty(), "nothing scored yet");
        s.begin(0);
        for (m, mean) in [(0, 1.0), (1, 1.2_f64.sqrt()), (2, 3.0)] {
            s.record(0, m, &[mean]);
        }
        s.score(0, &[0.0]); // errors 1, 1.2 (inside 2x), 9 (outside)
        s.weights(0, 0..3, &mut out);
        assert_eq!(out.len(), 2, "{out:?}");
        let (w0, w1) = (out[0].1, out[1].1);
        assert!((w0 + w1 - 1.0).abs() < 1e-12);
        assert!((w0 / w1 - 1.2).abs() < 1e-9, "weights 1/E: {w0} {w1}");
        // An exact member takes all the weight.
        let mut s = OnlineScores::new(2, 1, 1.0);
        s.begin(0);
        s.record(0, 0, &[0.5]);
        s.record(0, 1, &[0.0]);
        s.score(0, &[0.0]);
        s.weights(0, 0..2, &mut out);
        assert_eq!(out, vec![(1, 1.0)]);
        // An error that overflowed to infinity counts as unscored; weights stay finite.
        let mut s = OnlineScores::new(2, 1, 1.0);
        s.begin(0);
        s.record(0, 0, &[1e200]);
        s.record(0, 1, &[1.0]);
        s.score(0, &[0.0]);
        assert!(s.error(0, 0).is_infinite());
        s.weights(0, 0..2, &mut out);
        assert_eq!(out, vec![(1, 1.0)]);
        assert_eq!(s.best(0, 0..2), Some(1));
    }
}
