//! Where a direction's results go in the running gateway: the iceoryx2
//! publisher, the recording, the log.

use crate::clock::monotonic_ns;
use crate::direction::{DirectionEvent, DirectionSink};
use crate::ipc::SampleSender;
use crate::record::{SampleTopic, SessionRecorder};
use tactile_signal::{Sample, Side};

/// One direction's outlets, borrowed from the gateway for one call.
pub(crate) struct Sink<'a> {
    pub(crate) tx: &'a SampleSender,
    pub(crate) recording: Option<&'a SessionRecorder>,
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
        if let Some(r) = self.recording {
            r.sample(SampleTopic::new(self.side, true), self.wall(now_ns), sample);
        }
    }

    fn record_output(&mut self, now_ns: u64, sample: &Sample) {
        if let Some(r) = self.recording {
            r.sample(
                SampleTopic::new(self.side, false),
                self.wall(now_ns),
                sample,
            );
        }
    }

    fn event(&mut self, now_ns: u64, event: DirectionEvent) {
        let side = self.side.name();
        let json = match event {
            DirectionEvent::SessionStart { sequence, resync } => {
                tracing::info!(side, sequence, resync, "stream started");
                serde_json::json!({"event": "session-start", "side": side, "sequence": sequence, "resync": resync})
            }
            DirectionEvent::StreamLost { last_sequence } => {
                tracing::warn!(
                    side,
                    last_sequence,
                    "stream lost: no sample within the stream timeout"
                );
                serde_json::json!({"event": "stream-lost", "side": side, "last_sequence": last_sequence})
            }
            DirectionEvent::SafetyEngaged { sequence, reason } => {
                tracing::warn!(
                    side,
                    sequence,
                    reason = reason.label(),
                    "safety hold engaged: holding position, ramping force to zero"
                );
                serde_json::json!({"event": "safety-engaged", "side": side, "sequence": sequence, "reason": reason.label()})
            }
            DirectionEvent::SafetyReleased { sequence } => {
                tracing::info!(side, sequence, "safety hold released by a real sample");
                serde_json::json!({"event": "safety-released", "side": side, "sequence": sequence})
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
                serde_json::json!({"event": "rejecting", "side": side, "reason": reason.label(),
                    "message": reason.to_string(), "rejected": rejected, "received": received})
            }
            DirectionEvent::PredictorReloaded { predictor } => {
                tracing::info!(side, predictor = predictor.label(), "predictor reloaded");
                serde_json::json!({"event": "predictor-reloaded", "side": side, "predictor": predictor.label()})
            }
        };
        if let Some(r) = self.recording {
            let mut json = json;
            json["t_ns"] = serde_json::Value::from(self.wall(now_ns));
            r.event(self.wall(now_ns), json);
        }
    }
}
