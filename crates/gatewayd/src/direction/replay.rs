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
    /// Whether [`feed`](Replay::feed) starts the predictor afresh: false
    /// for the outputs since an earlier replay ([`Direction::replay_since`]).
    from_start: bool,
    rows: Vec<(u64, [f64; MAX_CHANNELS])>,
}

impl Replay {
    /// Feeds `predictor` the outputs, oldest first (reset first unless this
    /// replay continues an earlier one).
    pub fn feed(&self, predictor: &mut dyn Predictor) {
        if self.from_start {
            predictor.reset();
        }
        for (seq, values) in &self.rows {
            let _ = predictor.observe(*seq, &values[..self.channels]);
        }
    }

    /// The outputs it holds.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether it holds no output.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }
}

/// A swap feeds the new predictor on the forwarding thread the outputs
/// published since its replay; above this many, the gateway hands it back
/// to the reload thread with [`Direction::replay_since`] first. At ~20 µs an
/// output for a network chain (the reload bench), this keeps the swap's
/// stall a fraction of a sample period.
pub const SWAP_CATCH_UP: u64 = 8;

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
            from_start: true,
            rows,
        }
    }

    /// The outputs a swap after `replay` would feed on the forwarding
    /// thread (the whole session's if a new one began since).
    pub fn catch_up(&self, replay: &Replay) -> u64 {
        match &self.session {
            Some(s) if replay.session == self.metrics.counters.sessions => s
                .next_out
                .saturating_sub(replay.next.max(s.schedule.start_sequence())),
            Some(s) => s.next_out - s.schedule.start_sequence(),
            None => 0,
        }
    }

    /// The outputs published since `replay`, for a predictor already fed
    /// it (a fresh [`replay`](Direction::replay) if a new session began).
    pub fn replay_since(&self, replay: &Replay) -> Replay {
        let Some(s) = &self.session else {
            return self.replay();
        };
        if replay.session != self.metrics.counters.sessions {
            return self.replay();
        }
        let first = s.schedule.start_sequence().max(replay.next);
        Replay {
            session: replay.session,
            next: s.next_out,
            channels: self.channels,
            from_start: false,
            rows: self
                .outputs
                .recent(first, s.next_out)
                .map(|rec| (rec.sequence, rec.values))
                .collect(),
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
