//! The fates of a whole stream, and what they add up to.

use super::{Fate, Timeliness};

/// One copy of a sample arriving.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Delivery {
    /// Arrival time from the stream's start (sample 0's send time), ns.
    pub arrival_ns: u64,
    /// Which sample.
    pub sequence: u64,
    /// Whether this is the duplicate copy.
    pub duplicate: bool,
}

/// Samples in a stream that were delivered on time, late, or lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TimelinessCounts {
    /// Earliest copy within the budget.
    pub on_time: usize,
    /// Delivered, but after the budget.
    pub late: usize,
    /// Never delivered.
    pub lost: usize,
}

/// The fates of a whole stream of samples sent at a fixed period.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    pub(super) period_ns: u64,
    pub(super) fates: Vec<Fate>,
}

impl Schedule {
    /// The send period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.fates.len()
    }

    /// Whether the stream is empty.
    pub fn is_empty(&self) -> bool {
        self.fates.is_empty()
    }

    /// The per-sample fates, by sequence.
    pub fn fates(&self) -> &[Fate] {
        &self.fates
    }

    /// The send time of sample `sequence` from the stream's start, ns.
    pub fn send_ns(&self, sequence: usize) -> u64 {
        sequence as u64 * self.period_ns
    }

    /// The arrival of the earliest copy of sample `sequence` from the stream's
    /// start, ns; `None` if lost or out of range.
    pub fn arrival_ns(&self, sequence: usize) -> Option<u64> {
        let fate = self.fates.get(sequence)?;
        fate.earliest_delay_ns()
            .map(|d| self.send_ns(sequence).saturating_add(d))
    }

    /// Every copy that arrives, in arrival order (ties by sequence).
    pub fn deliveries(&self) -> Vec<Delivery> {
        let mut out = Vec::with_capacity(self.fates.len());
        for (i, fate) in self.fates.iter().enumerate() {
            let send = self.send_ns(i);
            if let Some(d) = fate.delay_ns {
                out.push(Delivery {
                    arrival_ns: send.saturating_add(d),
                    sequence: fate.sequence,
                    duplicate: false,
                });
            }
            if let Some(d) = fate.duplicate_delay_ns {
                out.push(Delivery {
                    arrival_ns: send.saturating_add(d),
                    sequence: fate.sequence,
                    duplicate: true,
                });
            }
        }
        out.sort_unstable();
        out
    }

    /// Classifies each sample against a latency budget counted from its send
    /// time (the deadline of sample `n` is `n * period + budget_ns`).
    pub fn classify(&self, budget_ns: u64) -> Vec<Timeliness> {
        self.fates.iter().map(|f| f.timeliness(budget_ns)).collect()
    }

    /// Counts of [`Schedule::classify`].
    pub fn counts(&self, budget_ns: u64) -> TimelinessCounts {
        let mut c = TimelinessCounts::default();
        for f in &self.fates {
            match f.timeliness(budget_ns) {
                Timeliness::OnTime => c.on_time += 1,
                Timeliness::Late => c.late += 1,
                Timeliness::Lost => c.lost += 1,
            }
        }
        c
    }

    /// Share of first copies that arrive before some sample sent earlier
    /// (i.e. they overtook it); duplicates are ignored.
    pub fn reordered_fraction(&self) -> f64 {
        let mut latest = None::<u64>;
        let mut delivered = 0usize;
        let mut overtaking = 0usize;
        for (i, f) in self.fates.iter().enumerate() {
            if let Some(d) = f.delay_ns {
                let arrival = self.send_ns(i).saturating_add(d);
                delivered += 1;
                if latest.is_some_and(|l| arrival < l) {
                    overtaking += 1;
                }
                latest = Some(latest.map_or(arrival, |l| l.max(arrival)));
            }
        }
        if delivered == 0 {
            0.0
        } else {
            overtaking as f64 / delivered as f64
        }
    }
}
