//! The recent outputs, kept so that a true sample arriving after its
//! substitute can be scored against it and fed back to the predictor, and so
//! that a reloaded predictor can be given the stream's recent history.

use tactile_signal::{MAX_CHANNELS, Sample};

/// What was published for a sequence number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum OutStatus {
    Empty,
    Real,
    Substituted,
    /// A substitute whose true sample has since arrived and been scored.
    Corrected,
}

/// One published output.
#[derive(Debug, Clone, Copy)]
pub(crate) struct OutRecord {
    pub(crate) sequence: u64,
    pub(crate) status: OutStatus,
    pub(crate) values: [f64; MAX_CHANNELS],
    pub(crate) variance: [f64; MAX_CHANNELS],
    /// For a substitute, the shadow hold it replaced: the last real sample
    /// forwarded before it (scored beside it when the truth arrives).
    pub(crate) hold: [f64; MAX_CHANNELS],
}

const EMPTY_RECORD: OutRecord = OutRecord {
    sequence: u64::MAX,
    status: OutStatus::Empty,
    values: [0.0; MAX_CHANNELS],
    variance: [0.0; MAX_CHANNELS],
    hold: [0.0; MAX_CHANNELS],
};

/// The last `len` outputs in a ring indexed by `sequence mod len`.
#[derive(Debug)]
pub(crate) struct ScoreWindow {
    records: Vec<OutRecord>,
}

impl ScoreWindow {
    /// An empty window of `len` outputs (at least one).
    pub(crate) fn new(len: usize) -> ScoreWindow {
        ScoreWindow {
            records: vec![EMPTY_RECORD; len.max(1)],
        }
    }

    fn slot(&self, sequence: u64) -> usize {
        (sequence % self.records.len() as u64) as usize
    }

    /// Remembers the output published for `sequence`; `hold` is the shadow
    /// hold a substitute replaced (a real output is its own).
    pub(crate) fn store(
        &mut self,
        sequence: u64,
        status: OutStatus,
        out: &Sample,
        hold: &[f64; MAX_CHANNELS],
    ) {
        let slot = self.slot(sequence);
        self.records[slot] = OutRecord {
            sequence,
            status,
            values: out.values,
            variance: out.variance,
            hold: *hold,
        };
    }

    /// The output of `sequence`, unless it has left the window.
    pub(crate) fn get_mut(&mut self, sequence: u64) -> Option<&mut OutRecord> {
        let slot = self.slot(sequence);
        let record = &mut self.records[slot];
        (record.sequence == sequence).then_some(record)
    }

    /// The outputs still held of `first_sequence..next_out`, oldest first
    /// (the window reaches back at most its length from `next_out`).
    pub(crate) fn recent(
        &self,
        first_sequence: u64,
        next_out: u64,
    ) -> impl Iterator<Item = &OutRecord> {
        let first = next_out
            .saturating_sub(self.records.len() as u64)
            .max(first_sequence);
        (first..next_out).filter_map(move |seq| {
            let record = &self.records[self.slot(seq)];
            (record.sequence == seq && record.status != OutStatus::Empty).then_some(record)
        })
    }

    /// Forgets every output.
    pub(crate) fn clear(&mut self) {
        self.records.iter_mut().for_each(|r| *r = EMPTY_RECORD);
    }
}
