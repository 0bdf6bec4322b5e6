//! `select = "stacked"`: per channel, an affine combination of a chain's
//! members fitted online to the late truths (stacked regression).
//!
//! The chain's last member is the anchor `h` (its floor, normally the
//! hold); the `k` others are the regressors. Per channel the published
//! mean is
//!
//! ```text
//! y = h + sum_m g[m] (p_m - h)
//! ```
//!
//! (weight `g[m]` on member `m`, `1 - sum g` on the anchor). From each
//! scored substitute that every member predicted, with `x_m = p_m - h` and
//! `t = truth - h`, exponentially weighted normal equations
//!
//! ```text
//! A <- A + beta (x x^T - A),   b <- b + beta (x t - b),   beta = 1 - 2^(-1 / STACK_HALF_LIFE)
//! g = (A + r I)^-1 (b + r prior),   r = STACK_RIDGE * tr(A) / k
//! ```
//!
//! where `prior` puts gain 1 on the member with the lowest recent error
//! ([`crate::select`]'s scores; all zeros when that is the anchor). So `g`
//! minimises the weighted squared error of the substitutes plus a ridge
//! pulling toward the best member alone; the ridge is relative to
//! `tr(A) / k`, the members' mean squared spread about the anchor, so it
//! does not depend on the channel's units. The chain publishes by the
//! `lowest-error` rule instead until [`STACK_WARM_UP`] substitutes are
//! scored, and for a channel where a member did not predict or fails the
//! variance gate (the gains were fitted with every member) or where the
//! combination's variance would not be finite. The published variance is
//! the best member's plus the squared distance from its mean,
//! `var_best + (y - p_best)^2`.
//!
//! Why a regression rather than a choice or a convex mean: on the real
//! operator trace the members' errors are strongly correlated (ResNet
//! against FC 0.6 to 1.0 per channel), one member is best at every burst
//! depth, and neither `lowest-error` nor `inverse-error` nor a
//! minimum-variance convex mean beat it there. What the late truths do
//! show is a per-channel gain: where the best network under- or
//! over-predicts the motion away from the hold, a gain beside 1 (and a
//! little of the others) corrects it, which a convex mean cannot express.
//! [`STACK_HALF_LIFE`] and [`STACK_RIDGE`] were chosen on the validation
//! split of the real-trace replay (`docs/performance.md`).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::cholesky::llt::solve::{solve_in_place, solve_in_place_scratch};
use faer::{MatMut, MatRef, Par};

/// Scored substitutes that halve the weight of the normal equations' past.
pub const STACK_HALF_LIFE: f64 = 2000.0;

/// The ridge toward the best member alone, relative to `tr(A) / k`.
pub const STACK_RIDGE: f64 = 0.1;

/// Substitutes scored (every member predicting) before the gains are used.
pub const STACK_WARM_UP: u64 = 20;

/// The normal equations and gains of every channel.
pub(crate) struct Stack {
    /// Regressors: every member but the last (the anchor).
    k: usize,
    channels: usize,
    beta: f64,
    /// `[channels × k × k]`, column-major per channel.
    a: Vec<f64>,
    /// `[channels × k]`.
    b: Vec<f64>,
    /// `[channels × k]`: the gains of the latest fit.
    gain: Vec<f64>,
    /// Substitutes scored into the normal equations.
    updates: u64,
    /// Scratch: the regularised matrix (factored in place) and the faer stack.
    factor: Vec<f64>,
    mem: MemBuffer,
}

impl std::fmt::Debug for Stack {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stack")
            .field("regressors", &self.k)
            .field("updates", &self.updates)
            .field("gain", &self.gain)
            .finish_non_exhaustive()
    }
}

impl Clone for Stack {
    fn clone(&self) -> Stack {
        Stack {
            a: self.a.clone(),
            b: self.b.clone(),
            gain: self.gain.clone(),
            factor: self.factor.clone(),
            mem: Self::scratch(self.k),
            ..*self
        }
    }
}

impl Stack {
    /// `members >= 2` (the chain checks it).
    pub(crate) fn new(members: usize, channels: usize) -> Stack {
        let k = members - 1;
        Stack {
            k,
            channels,
            beta: 1.0 - 0.5_f64.powf(1.0 / STACK_HALF_LIFE),
            a: vec![0.0; channels * k * k],
            b: vec![0.0; channels * k],
            gain: vec![0.0; channels * k],
            updates: 0,
            factor: vec![0.0; k * k],
            mem: Self::scratch(k),
        }
    }

    fn scratch(k: usize) -> MemBuffer {
        let factor = cholesky_in_place_scratch::<f64>(k, Par::Seq, Default::default());
        let solve = solve_in_place_scratch::<f64>(k, 1, Par::Seq);
        MemBuffer::new(factor.or(solve))
    }

    /// Whether the gains are fitted.
    pub(crate) fn ready(&self) -> bool {
        self.updates >= STACK_WARM_UP
    }

    /// Adds one scored substitute: `means` is `[members × channels]` (every
    /// member predicted), then refits every channel's gains, each toward
    /// `best(channel)` (a member index; the anchor's means no prior gain).
    /// A substitute with a non-finite spread or truth is skipped.
    pub(crate) fn update(&mut self, means: &[f64], truth: &[f64], best: impl Fn(usize) -> usize) {
        let (k, n) = (self.k, self.channels);
        let anchor = |c: usize| means[k * n + c];
        // Squares finite, so every product below is too.
        let finite = (0..n).all(|c| {
            let h = anchor(c);
            (truth[c] - h).powi(2).is_finite()
                && (0..k).all(|m| (means[m * n + c] - h).powi(2).is_finite())
        });
        if !finite {
            return;
        }
        self.updates += 1;
        for c in 0..n {
            let h = anchor(c);
            let t = truth[c] - h;
            let x = |m: usize| means[m * n + c] - h;
            let a = &mut self.a[c * k * k..(c + 1) * k * k];
            let b = &mut self.b[c * k..(c + 1) * k];
            for j in 0..k {
                for i in 0..k {
                    a[j * k + i] += self.beta * (x(i) * x(j) - a[j * k + i]);
                }
                b[j] += self.beta * (x(j) * t - b[j]);
            }
        }
        if self.ready() {
            for c in 0..n {
                self.fit(c, best(c));
            }
        }
    }

    /// `g = (A + r I)^-1 (b + r prior)`; the prior alone when `A` carries
    /// nothing (every member agreeing with the anchor) or the solve fails.
    fn fit(&mut self, c: usize, best: usize) {
        let k = self.k;
        let a = &self.a[c * k * k..(c + 1) * k * k];
        let trace: f64 = (0..k).map(|i| a[i * k + i]).sum();
        let gain = &mut self.gain[c * k..(c + 1) * k];
        let prior = |m: usize| if m == best { 1.0 } else { 0.0 };
        let r = STACK_RIDGE * trace / k as f64;
        if !(r.is_finite() && r > 0.0) {
            (0..k).for_each(|m| gain[m] = prior(m));
            return;
        }
        self.factor.copy_from_slice(a);
        for i in 0..k {
            self.factor[i * k + i] += r;
        }
        for (m, g) in gain.iter_mut().enumerate() {
            *g = self.b[c * k + m] + r * prior(m);
        }
        let factored = cholesky_in_place(
            MatMut::from_column_major_slice_mut(&mut self.factor, k, k),
            Default::default(),
            Par::Seq,
            MemStack::new(&mut self.mem),
            Default::default(),
        );
        if factored.is_err() {
            (0..k).for_each(|m| gain[m] = prior(m));
            return;
        }
        let l = MatRef::from_column_major_slice(&self.factor, k, k);
        let rhs = MatMut::from_column_major_slice_mut(gain, k, 1);
        solve_in_place(l, rhs, Par::Seq, MemStack::new(&mut self.mem));
        if gain.iter().any(|g| !g.is_finite()) {
            (0..k).for_each(|m| gain[m] = prior(m));
        }
    }

    /// The stacked mean of channel `c` from the members' means there
    /// (`mean(m)`, the anchor last).
    pub(crate) fn combine(&self, c: usize, mean: impl Fn(usize) -> f64) -> f64 {
        let h = mean(self.k);
        let gain = &self.gain[c * self.k..(c + 1) * self.k];
        h + gain
            .iter()
            .enumerate()
            .map(|(m, g)| g * (mean(m) - h))
            .sum::<f64>()
    }

    /// Channel `c`'s gains (the anchor's weight is `1 - sum`).
    #[cfg(test)]
    pub(crate) fn gains(&self, c: usize) -> &[f64] {
        &self.gain[c * self.k..(c + 1) * self.k]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Members 0 and 1 and the anchor (2); the truth moves 1.3 times as far
    /// from the anchor as member 0 says.
    #[test]
    fn the_gains_recover_a_member_that_under_predicts_the_motion() {
        let mut s = Stack::new(3, 1);
        assert!(!s.ready());
        for i in 0..5000 {
            let step = ((i as f64) * 0.37).sin();
            let noise = ((i as f64) * 1.91).cos() * 0.5;
            let means = [step, step + noise, 0.0];
            s.update(&means, &[1.3 * step], |_| 0);
        }
        assert!(s.ready());
        let g = s.gains(0);
        // Member 1 is member 0 plus noise, so the slope 1.3 goes mostly to
        // member 0; the ridge (0.1 of the mean spread) pulls toward (1, 0).
        assert!((g[0] + g[1] - 1.3).abs() < 0.05, "{g:?}");
        assert!(g[0] > 1.15 && g[1].abs() < 0.1, "{g:?}");
        let y = s.combine(0, |m| [1.0, 1.0, 0.0][m]);
        assert!((y - g[0] - g[1]).abs() < 1e-12);
    }

    #[test]
    fn identical_members_or_non_finite_spreads_keep_the_prior() {
        let mut s = Stack::new(3, 2);
        for _ in 0..100 {
            s.update(&[1.0, 1.0, 1.0, 1.0, 1.0, 1.0], &[2.0, 3.0], |c| c);
        }
        assert_eq!(s.gains(0), &[1.0, 0.0], "channel 0 toward member 0");
        assert_eq!(s.gains(1), &[0.0, 1.0], "channel 1 toward member 1");
        let before = s.a.clone();
        s.update(
            &[f64::MAX, -f64::MAX, 0.0, 0.0, 1.0, 1.0],
            &[0.0, 0.0],
            |_| 0,
        );
        s.update(&[0.0, 0.0, 0.0, 0.0, 1.0, 1.0], &[f64::NAN, 0.0], |_| 0);
        assert_eq!(s.a, before, "skipped");
        assert!(s.gains(0).iter().chain(s.gains(1)).all(|g| g.is_finite()));
    }
}
