//! A reload's view of a direction: its recent outputs copied for a
//! predictor built on another thread, and the swap at a sample boundary.

use tactile_predictor::Predictor;
use tactile_signal::MAX_CHANNELS;

use super::{Direction, DirectionEvent, DirectionSink};

/// A direction's recent outputs, copied for a predictor that is built and
/// fed on another thread.
#[derive(Debug, Clone)]
pub struct Replay {
    session: u64,
    next: u64,
    channels: usize,
    rows: Vec<(u64, [f64; MAX_CHANNELS])>,
}

impl Replay {
    /// Resets `predictor` and feeds it the outputs, oldest first.
    pub fn feed(&self, predictor: &mut dyn Predictor) {
        predictor.reset();
        for (seq, values) in &self.rows {
            let _ = predictor.observe(*seq, &values[..self.channels]);
        }
    }
}

impl Direction {
    /// The recent outputs of the running session, for a predictor being
    /// built off the forwarding thread ([`Replay::feed`]).
    pub fn replay(&self) -> Replay {
        let rows = match &self.session {
            Some(s) => self
                .outputs
                .recent(s.schedule.start_sequence(), s.next_out)
                .map(|rec| (rec.sequence, rec.values))
                .collect(),
            None => Vec::new(),
        };
        Replay {
            session: self.metrics.counters.sessions,
            next: self.session.as_ref().map_or(0, |s| s.next_out),
            channels: self.channels,
            rows,
        }
    }

    /// Swaps in `predictor`, already fed `replay` off the forwarding thread:
    /// only the outputs published since the replay was taken are fed here
    /// (all of the session's if a new session began meanwhile). Returns the
    /// old predictor, for the caller to drop off the forwarding thread (a
    /// GP joins its refit thread on drop).
    pub fn swap_predictor(
        &mut self,
        mut predictor: Box<dyn Predictor>,
        replay: &Replay,
        now_ns: u64,
        sink: &mut impl DirectionSink,
    ) -> Box<dyn Predictor> {
        if let Some(s) = &self.session {
            let from = if replay.session == self.metrics.counters.sessions {
                replay.next
            } else {
                predictor.reset();
                0
            };
            let first = s.schedule.start_sequence().max(from);
            for rec in self.outputs.recent(first, s.next_out) {
                let _ = predictor.observe(rec.sequence, &rec.values[..self.channels]);
            }
        } else {
            predictor.reset();
        }
        let old = std::mem::replace(&mut self.predictor, predictor);
        sink.event(
            now_ns,
            DirectionEvent::PredictorReloaded {
                predictor: self.predictor.id(),
            },
        );
        old
    }
}
