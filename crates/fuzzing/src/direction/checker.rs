//! The sink that checks every output of the direction as it leaves.

use std::collections::HashSet;
use tactile_gatewayd::{DirectionEvent, DirectionParams, DirectionSink, Envelope};

use tactile_signal::{Sample, SampleFlags, Schema};

/// Where the direction's outputs go; panics on the first that breaks an
/// invariant of [`crate::direction`].
pub(super) struct Checker {
    schema: Schema,
    envelope: Vec<Envelope>,
    /// The running session: its start sequence and the last one published
    /// in order.
    session: Option<(u64, Option<u64>)>,
    /// Sequences of the session whose late truth was forwarded (`LATE`).
    late: HashSet<u64>,
    previous: Option<Vec<f64>>,
}

impl Checker {
    pub(super) fn new(params: &DirectionParams) -> Checker {
        Checker {
            schema: params.schema.clone(),
            envelope: params.safety.envelope.clone(),
            session: None,
            late: HashSet::new(),
            previous: None,
        }
    }

    /// The producer's signal at `sequence`: a slow sinusoid per channel well
    /// inside its envelope, so that unmodified arrivals pass the gate.
    pub(super) fn smooth(&self, sequence: u64) -> Vec<f64> {
        self.envelope
            .iter()
            .enumerate()
            .map(|(c, e)| {
                let phase = (sequence % 100_000) as f64 * 1e-3 + c as f64;
                let centre = 0.5 * (e.min + e.max);
                let half = 0.5 * (e.max - e.min);
                centre + 0.5 * half * phase.sin()
            })
            .collect()
    }
}

impl DirectionSink for Checker {
    fn publish(&mut self, sample: &Sample) {
        let seq = sample.sequence;
        let Some((start, last)) = self.session.as_mut() else {
            panic!("sample {seq} published outside a session");
        };
        if sample.sample_flags().contains(SampleFlags::LATE) {
            // With `forward-late`, the truth of a substituted sample follows
            // its substitute: once, and only for a sequence already out.
            assert!(
                last.is_some_and(|l| *start <= seq && seq <= l),
                "late sample {seq} was never substituted"
            );
            assert!(self.late.insert(seq), "late sample {seq} forwarded twice");
        } else {
            match *last {
                None => assert_eq!(seq, *start, "a session's first output is not its start"),
                Some(l) => assert_eq!(Some(seq), l.checked_add(1), "output after {l} out of order"),
            }
            *last = Some(seq);
        }
        if let Err(reject) = sample.validate(&self.schema) {
            panic!("published sample {seq} fails validation: {reject:?}");
        }
        let values = sample.values();
        for (c, (v, e)) in values.iter().zip(&self.envelope).enumerate() {
            assert!(
                v.is_finite() && e.min <= *v && *v <= e.max,
                "sample {seq} channel {c}: {v} outside {e:?}"
            );
            if let Some(p) = &self.previous {
                let tolerance = e.max_step * (1.0 + 1e-9) + 1e-12;
                assert!(
                    (v - p[c]).abs() <= tolerance,
                    "sample {seq} channel {c}: step {} -> {v} exceeds {}",
                    p[c],
                    e.max_step
                );
            }
        }
        assert!(
            sample
                .variances()
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0)
        );
        self.previous = Some(values.to_vec());
    }

    fn record_input(&mut self, _: u64, _: &Sample) {}

    fn record_output(&mut self, _: u64, _: &Sample) {}

    fn event(&mut self, _: u64, event: DirectionEvent) {
        match event {
            DirectionEvent::SessionStart { sequence, .. } => {
                self.session = Some((sequence, None));
                self.late.clear();
            }
            DirectionEvent::StreamLost { last_sequence } => {
                let last = self.session.take().and_then(|(_, last)| last);
                assert_eq!(
                    last,
                    Some(last_sequence),
                    "StreamLost names another sequence"
                );
            }
            _ => {}
        }
    }
}
