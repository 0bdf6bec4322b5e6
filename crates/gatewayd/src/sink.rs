//! Where a direction's results go in the running gateway: the iceoryx2
//! publisher, the recording, the log.

use crate::clock::monotonic_ns;
use crate::direction::{DirectionEvent, DirectionSink};
use crate::events::{EventKind, EventRecord};
use crate::ipc::SampleSender;
use crate::observers::Observers;
use crate::record::SampleTopic;
use tactile_signal::{Sample, Side};

/// One direction's outlets, borrowed from the gateway for one call.
pub(crate) struct Sink<'a> {
    pub(crate) tx: &'a SampleSender,
    pub(crate) observers: &'a Observers,
    pub(crate) side: Side,
    pub(crate) wall_offset_ns: i128,
    pub(crate) publish_errors: &'a mut u64,
}

impl Sink<'_> {
    fn wall(&self, now: u64) -> u64 {
        (i128::from(now) + self.wall_offset_ns).max(0) as u64
    }
}

impl DirectionSink for Sink<'_> {
    fn clock_ns(&mut self) -> Option<u64> {
        Some(monotonic_ns())
    }

    fn publish(&mut self, sample: &Sample) {
        if let Err(e) = self.tx.send(sample) {
            *self.publish_errors += 1;
            if *self.publish_errors == 1 || (*self.publish_errors).is_power_of_two() {
                tracing::error!(count = *self.publish_errors, "{e}");
            }
        }
    }

    fn record_input(&mut self, now_ns: u64, sample: &Sample) {
        let topic = SampleTopic::new(self.side, true);
        self.observers.sample(topic, self.wall(now_ns), sample);
    }

    fn record_output(&mut self, now_ns: u64, sample: &Sample) {
        let topic = SampleTopic::new(self.side, false);
        self.observers.sample(topic, self.wall(now_ns), sample);
    }

    fn event(&mut self, now_ns: u64, event: DirectionEvent) {
        let side = self.side.name();
        let record = |kind| EventRecord::new(kind, self.side, self.wall(now_ns));
        let record = match event {
            DirectionEvent::SessionStart { sequence, resync } => {
                tracing::info!(side, sequence, resync, "stream started");
                EventRecord {
                    sequence: Some(sequence),
                    resync: Some(resync),
                    ..record(EventKind::SessionStart)
                }
            }
            DirectionEvent::StreamLost { last_sequence } => {
                tracing::warn!(
                    side,
                    last_sequence,
                    "stream lost: no sample within the stream timeout"
                );
                EventRecord {
                    last_sequence: Some(last_sequence),
                    ..record(EventKind::StreamLost)
                }
            }
            DirectionEvent::SafetyEngaged { sequence, reason } => {
                tracing::warn!(
                    side,
                    sequence,
                    reason = reason.label(),
                    "safety hold engaged: holding position, ramping force to zero"
                );
                EventRecord {
                    sequence: Some(sequence),
                    reason: Some(reason.label().to_owned()),
                    ..record(EventKind::SafetyEngaged)
                }
            }
            DirectionEvent::SafetyReleased { sequence } => {
                tracing::info!(side, sequence, "safety hold released by a real sample");
                EventRecord {
                    sequence: Some(sequence),
                    ..record(EventKind::SafetyReleased)
                }
            }
            DirectionEvent::Rejecting {
                reason,
                rejected,
                received,
            } => {
                tracing::warn!(
                    side,
                    rejected,
                    received,
                    reason = %reason,
                    "rejecting input samples: {rejected} of the last {received} ({reason})"
                );
                EventRecord {
                    reason: Some(reason.label().to_owned()),
                    message: Some(reason.to_string()),
                    rejected: Some(rejected),
                    received: Some(received),
                    ..record(EventKind::Rejecting)
                }
            }
            DirectionEvent::PredictorReloaded { predictor } => {
                tracing::info!(side, predictor = predictor.label(), "predictor reloaded");
                EventRecord {
                    predictor: Some(predictor.label().to_owned()),
                    ..record(EventKind::PredictorReloaded)
                }
            }
        };
        self.observers.event(&record);
    }
}
