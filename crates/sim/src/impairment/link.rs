//! One direction of a link deciding each sample's fate as it is sent.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::Impairment;
use super::model::LossModel;

fn ms_to_ns(ms: f64) -> u64 {
    // Saturates for absurd heavy-tail draws instead of wrapping.
    (ms * 1e6).round().clamp(0.0, u64::MAX as f64) as u64
}

/// What the link did to one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Fate {
    /// The sample's index in the stream.
    pub sequence: u64,
    /// Delay of the (first) copy from the send time, ns; `None` if lost.
    pub delay_ns: Option<u64>,
    /// Delay of the duplicate copy, ns, if one was made.
    pub duplicate_delay_ns: Option<u64>,
    /// Whether the explicit reorderer held the sample back.
    pub held_back: bool,
}

impl Fate {
    /// Whether no copy arrives.
    pub fn is_lost(&self) -> bool {
        self.delay_ns.is_none()
    }

    /// The delay of the earliest copy, ns.
    pub fn earliest_delay_ns(&self) -> Option<u64> {
        match (self.delay_ns, self.duplicate_delay_ns) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, None) => a,
            (None, b) => b,
        }
    }

    /// Classifies the sample against a latency budget counted from its send
    /// time: on time if its earliest copy arrives within `budget_ns`.
    pub fn timeliness(&self, budget_ns: u64) -> Timeliness {
        Timeliness::classify(self.earliest_delay_ns(), budget_ns)
    }
}

/// Whether a sample met its deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Timeliness {
    /// Arrived at or before the deadline.
    OnTime,
    /// Arrived after the deadline.
    Late,
    /// Never arrived.
    Lost,
}

impl Timeliness {
    /// Classifies an arrival (`None` = never) against a deadline on the same
    /// clock: `arrival ≤ deadline` is on time.
    pub fn classify(arrival: Option<u64>, deadline: u64) -> Timeliness {
        match arrival {
            None => Timeliness::Lost,
            Some(t) if t <= deadline => Timeliness::OnTime,
            Some(_) => Timeliness::Late,
        }
    }
}

/// One direction of an impaired link, deciding the fate of each sample as it
/// is sent. Deterministic: the `n`-th call to [`Link::transmit`] returns the
/// same fate for the same impairment and seed.
#[derive(Debug, Clone)]
pub struct Link {
    pub(super) model: Impairment,
    pub(super) loss_rng: ChaCha8Rng,
    pub(super) delay_rng: ChaCha8Rng,
    pub(super) reorder_rng: ChaCha8Rng,
    pub(super) duplicate_rng: ChaCha8Rng,
    pub(super) bad: bool,
    pub(super) sequence: u64,
}

impl Link {
    /// Decides the fate of the next sample in the stream.
    pub fn transmit(&mut self) -> Fate {
        let m = &self.model;
        let lost = match m.loss {
            LossModel::None => false,
            LossModel::Bernoulli { probability } => self.loss_rng.random::<f64>() < probability,
            LossModel::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_in_good,
                loss_in_bad,
            } => {
                let h = if self.bad { loss_in_bad } else { loss_in_good };
                let lost = self.loss_rng.random::<f64>() < h;
                let u = self.loss_rng.random::<f64>();
                self.bad = if self.bad {
                    u >= p_bad_to_good
                } else {
                    u < p_good_to_bad
                };
                lost
            }
        };
        let mut delay_ms = m.draw_delay_ms(&mut self.delay_rng);
        let held_back =
            m.reorder_probability > 0.0 && self.reorder_rng.random::<f64>() < m.reorder_probability;
        if held_back {
            delay_ms += m.reorder_extra_ms;
        }
        let duplicated = m.duplicate_probability > 0.0
            && self.duplicate_rng.random::<f64>() < m.duplicate_probability;
        let duplicate_ms = duplicated.then(|| m.draw_delay_ms(&mut self.duplicate_rng));
        let sequence = self.sequence;
        self.sequence += 1;
        if lost {
            Fate {
                sequence,
                delay_ns: None,
                duplicate_delay_ns: None,
                held_back: false,
            }
        } else {
            Fate {
                sequence,
                delay_ns: Some(ms_to_ns(delay_ms)),
                duplicate_delay_ns: duplicate_ms.map(ms_to_ns),
                held_back,
            }
        }
    }

    /// The sequence number the next [`Link::transmit`] will decide.
    pub fn next_sequence(&self) -> u64 {
        self.sequence
    }
}
