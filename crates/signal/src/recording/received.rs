//! The real samples of an `/…/in` topic as a trace with gaps.
//!
//! An `/in` topic holds what reached the gateway: late samples out of order,
//! duplicates, and no row at all for a lost sample. Ordered by sequence
//! number with duplicates dropped, the received rows form a trace whose
//! consecutive rows are consecutive samples except across a *gap*, where
//! sequence numbers are missing; a window that spans a gap would teach a
//! predictor a jump that never happened, so consumers cut windows there
//! ([`windows_between_gaps`](crate::windows_between_gaps)).

use super::{Recording, RecordingError, SampleTopic};
use crate::schema::Schema;
use crate::trace::Trace;

/// A topic's received samples in sequence order, and where samples are missing.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceivedTrace {
    /// One row per distinct received sample, in sequence order.
    pub trace: Trace,
    /// Rows `i` (ascending) whose predecessor `i - 1` is not the previous sample.
    pub gaps: Vec<usize>,
    /// Sequence numbers between the first and last received that never arrived.
    pub missing: u64,
    /// Messages that repeated a sequence number already seen.
    pub duplicates: usize,
    /// Messages the schema rejects (wrong channel count, non-finite or
    /// out-of-limit value): left out, and a gap where they were.
    pub rejected: usize,
}

impl Recording {
    /// The valid samples of `topic` as they arrived, in sequence order, with
    /// their gaps. `rate_hz = None` takes the rate from the median step of the
    /// producer's time stamps between consecutive sequence numbers.
    pub fn received_trace(
        &self,
        topic: SampleTopic,
        schema: &Schema,
        rate_hz: Option<f64>,
    ) -> Result<ReceivedTrace, RecordingError> {
        let mut rejected = 0;
        let mut valid: Vec<_> = self
            .samples(topic)
            .iter()
            .map(|r| &r.value)
            .filter(|s| {
                let ok = s.validate(schema).is_ok();
                rejected += usize::from(!ok);
                ok
            })
            .collect();
        let received = valid.len();
        valid.sort_by_key(|s| s.sequence);
        valid.dedup_by_key(|s| s.sequence);
        let duplicates = received - valid.len();
        let mut gaps = Vec::new();
        let mut missing = 0u64;
        let mut steps_ns = Vec::new();
        for (i, pair) in valid.windows(2).enumerate() {
            let skipped = pair[1].sequence - pair[0].sequence - 1;
            if skipped > 0 {
                gaps.push(i + 1);
                missing += skipped;
            } else {
                steps_ns.push(
                    pair[1]
                        .source_time_ns
                        .saturating_sub(pair[0].source_time_ns),
                );
            }
        }
        let rate_hz = match rate_hz {
            Some(r) => r,
            None => {
                steps_ns.sort_unstable();
                match steps_ns.get(steps_ns.len() / 2) {
                    Some(&step) if step > 0 => 1e9 / step as f64,
                    _ => {
                        return Err(RecordingError::NoRate {
                            topic: topic.topic(),
                        });
                    }
                }
            }
        };
        let mut data = Vec::with_capacity(valid.len() * schema.len());
        for s in &valid {
            data.extend_from_slice(s.values());
        }
        let t0_ns = valid.first().map_or(0, |s| s.source_time_ns as i64);
        Ok(ReceivedTrace {
            trace: Trace::new(schema.clone(), rate_hz, t0_ns, data)?,
            gaps,
            missing,
            duplicates,
            rejected,
        })
    }
}
