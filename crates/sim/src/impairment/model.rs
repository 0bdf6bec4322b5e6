//! The validated impairment and its closed-form statistics.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Pareto, StandardNormal};

use super::{ImpairmentConfig, ImpairmentError, Link, Schedule};

/// The validated loss process.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum LossModel {
    None,
    Bernoulli {
        probability: f64,
    },
    GilbertElliott {
        p_good_to_bad: f64,
        p_bad_to_good: f64,
        loss_in_good: f64,
        loss_in_bad: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Jitter {
    None,
    Normal { std_ms: f64 },
    Pareto { scale_ms: f64, pareto: Pareto<f64> },
}

/// A validated impairment: produces [`Link`]s and [`Schedule`]s.
///
#[doc = include_str!("model.md")]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impairment {
    pub(super) config: ImpairmentConfig,
    pub(super) loss: LossModel,
    pub(super) base_ms: f64,
    pub(super) jitter: Jitter,
    pub(super) reorder_probability: f64,
    pub(super) reorder_extra_ms: f64,
    pub(super) duplicate_probability: f64,
}

impl Impairment {
    /// The perfect link: nothing lost, no delay.
    pub fn ideal() -> Self {
        ImpairmentConfig::default()
            .validate()
            .expect("the default configuration is valid")
    }

    /// The configuration this was validated from.
    pub fn config(&self) -> &ImpairmentConfig {
        &self.config
    }

    /// The stationary probability that a sample is lost.
    pub fn loss_rate(&self) -> f64 {
        match self.loss {
            LossModel::None => 0.0,
            LossModel::Bernoulli { probability } => probability,
            LossModel::GilbertElliott {
                p_good_to_bad: p,
                p_bad_to_good: r,
                loss_in_good: hg,
                loss_in_bad: hb,
            } => {
                let pi_b = p / (p + r);
                (1.0 - pi_b) * hg + pi_b * hb
            }
        }
    }

    /// The mean length of a loss burst (a maximal run of consecutive lost
    /// samples), in samples; `None` when nothing can be lost or every sample
    /// is lost (no burst ever ends).
    pub fn mean_loss_burst_length(&self) -> Option<f64> {
        let (pl, start) = match self.loss {
            LossModel::None => return None,
            LossModel::Bernoulli { probability: h } => (h, (1.0 - h) * h),
            LossModel::GilbertElliott {
                p_good_to_bad: p,
                p_bad_to_good: r,
                loss_in_good: hg,
                loss_in_bad: hb,
            } => {
                let pi_b = p / (p + r);
                let pi_g = 1.0 - pi_b;
                let pl = pi_g * hg + pi_b * hb;
                let start = pi_g * (1.0 - hg) * ((1.0 - p) * hg + p * hb)
                    + pi_b * (1.0 - hb) * (r * hg + (1.0 - r) * hb);
                (pl, start)
            }
        };
        (pl > 0.0 && start > 0.0).then(|| pl / start)
    }

    /// The mean number of consecutive samples spent in the Gilbert–Elliott bad
    /// state, `1 / P(bad → good)`; `None` for other loss models.
    pub fn mean_bad_state_length(&self) -> Option<f64> {
        match self.loss {
            LossModel::GilbertElliott { p_bad_to_good, .. } => Some(1.0 / p_bad_to_good),
            _ => None,
        }
    }

    /// A streaming link for one direction, reproducible from `seed`.
    pub fn link(&self, seed: u64) -> Link {
        let stream = |k: u64| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(k);
            rng
        };
        let mut loss_rng = stream(0);
        let bad = match self.loss {
            LossModel::GilbertElliott {
                p_good_to_bad: p,
                p_bad_to_good: r,
                ..
            } => loss_rng.random::<f64>() < p / (p + r),
            _ => false,
        };
        Link {
            model: *self,
            loss_rng,
            delay_rng: stream(1),
            reorder_rng: stream(2),
            duplicate_rng: stream(3),
            bad,
            sequence: 0,
        }
    }

    /// The fates of samples `0..n`, sent every `period_ns`, from a fresh
    /// [`Link`] seeded with `seed`.
    pub fn schedule(
        &self,
        n: usize,
        period_ns: u64,
        seed: u64,
    ) -> Result<Schedule, ImpairmentError> {
        if period_ns == 0 {
            return Err(ImpairmentError::ZeroPeriod);
        }
        let mut link = self.link(seed);
        let fates = (0..n).map(|_| link.transmit()).collect();
        Ok(Schedule { period_ns, fates })
    }

    pub(super) fn draw_delay_ms(&self, rng: &mut ChaCha8Rng) -> f64 {
        match self.jitter {
            Jitter::None => self.base_ms,
            Jitter::Normal { std_ms } => loop {
                // Rejection from N(base, σ²) restricted to [0, ∞); base ≥ 0 keeps
                // the acceptance probability at least 1/2.
                let z: f64 = StandardNormal.sample(rng);
                let d = self.base_ms + std_ms * z;
                if d >= 0.0 {
                    break d;
                }
            },
            Jitter::Pareto { scale_ms, pareto } => self.base_ms + pareto.sample(rng) - scale_ms,
        }
    }
}
