//! The reorder buffer: samples that overtook an earlier one wait here, in a
//! ring indexed by `sequence mod capacity`, until every earlier sequence
//! number has been published (for real or substituted).

use tactile_signal::Sample;

/// A received sample and when it arrived.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pending {
    pub(crate) sample: Sample,
    pub(crate) arrived_ns: u64,
}

/// At most `capacity` samples ahead of the next output.
#[derive(Debug)]
pub(crate) struct ReorderBuffer {
    slots: Vec<Option<Pending>>,
}

impl ReorderBuffer {
    /// An empty buffer of `capacity` slots (at least one).
    pub(crate) fn new(capacity: usize) -> ReorderBuffer {
        ReorderBuffer {
            slots: vec![None; capacity.max(1)],
        }
    }

    /// How far ahead of the next output a sample may be and still wait.
    pub(crate) fn capacity(&self) -> u64 {
        self.slots.len() as u64
    }

    fn slot(&self, sequence: u64) -> usize {
        (sequence % self.capacity()) as usize
    }

    /// Whether `sequence` is already waiting (a duplicate).
    pub(crate) fn holds(&self, sequence: u64) -> bool {
        self.slots[self.slot(sequence)].is_some_and(|p| p.sample.sequence == sequence)
    }

    /// Parks a sample; the caller has made room (`sequence < next + capacity`).
    pub(crate) fn insert(&mut self, pending: Pending) {
        let slot = self.slot(pending.sample.sequence);
        self.slots[slot] = Some(pending);
    }

    /// Takes `sequence` out if it is waiting.
    pub(crate) fn take(&mut self, sequence: u64) -> Option<Pending> {
        let slot = self.slot(sequence);
        match self.slots[slot] {
            Some(p) if p.sample.sequence == sequence => self.slots[slot].take(),
            _ => None,
        }
    }

    /// Forgets every waiting sample.
    pub(crate) fn clear(&mut self) {
        self.slots.iter_mut().for_each(|p| *p = None);
    }
}
