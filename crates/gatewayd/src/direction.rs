use hdrhistogram::Histogram;

use tactile_signal::{
    ChannelKind, MAX_CHANNELS, PredictorId, RejectReason, Sample, SampleFlags, Schema, Side,
    WIRE_VERSION,
};

use crate::score::OnlineScore;
use tactile_predictor::{PredictError, Predictor};

/// The timing and safety parameters of one direction, already validated.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionParams {
    /// The side whose samples flow through this direction.
    pub schema: Schema,
    /// Nominal sample period.
    pub period_ns: u64,
    /// Tolerance past the expected arrival before a sample counts as missing.
    pub slack_ns: u64,
    /// Silence after which the stream is declared lost and substitution stops.
    pub stream_timeout_ns: u64,
    /// Samples held back at most while an earlier one is still awaited.
    pub reorder_capacity: usize,
    /// How many recent outputs stay available for scoring late samples.
    pub score_window: usize,
    /// Forward late true samples (flagged LATE) in addition to the substitute.
    pub forward_late: bool,
    /// Compute the next prediction right after forwarding real samples
    /// ([`Predictor::prepare`]), so a miss costs a copy; off, the network
    /// runs at the deadline.
    pub predict_ahead: bool,
    /// A sequence jump larger than this starts a new session.
    pub resync_gap: u64,
    /// Arrivals per re-estimate of the arrival schedule.
    pub anchor_window: u64,
    /// Consecutive substitutions before the safety hold engages.
    pub max_predictions: u32,
    /// Predicted variance above which the safety hold engages.
    pub variance_limit: f64,
    /// Time over which the held force ramps to zero.
    pub force_ramp_ns: u64,
    /// |value| bound per channel applied to every output.
    pub output_limit: Vec<f64>,
    /// Scale per channel for `acc_range` (P99 − P1).
    pub accuracy_range: Vec<f64>,
}

/// Something the direction reports besides samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DirectionEvent {
    /// A stream started; `resync` when it replaced a running one.
    SessionStart {
        /// First sequence number of the session.
        sequence: u64,
        /// Whether a running session was replaced.
        resync: bool,
    },
    /// No sample for the stream timeout: substitution stopped.
    StreamLost {
        /// Last sequence published.
        last_sequence: u64,
    },
    /// The safety hold engaged.
    SafetyEngaged {
        /// First held sequence.
        sequence: u64,
        /// Why.
        reason: SafetyReason,
    },
    /// A real sample ended the safety hold.
    SafetyReleased {
        /// The real sample's sequence.
        sequence: u64,
    },
    /// New predictors were swapped in.
    PredictorReloaded {
        /// Which predictor now leads.
        predictor: PredictorId,
    },
}

/// Why the safety hold engaged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafetyReason {
    /// More consecutive substitutions than allowed.
    TooManyPredictions,
    /// The predicted variance exceeded the bound.
    UncertaintyGate,
    /// The predictor could not predict.
    PredictorFailed,
}

impl SafetyReason {
    /// Label for logs and events.
    pub const fn label(self) -> &'static str {
        match self {
            SafetyReason::TooManyPredictions => "too-many-predictions",
            SafetyReason::UncertaintyGate => "uncertainty-gate",
            SafetyReason::PredictorFailed => "predictor-failed",
        }
    }
}

/// Where a direction's results go: the wire, the recording, the log.
pub trait DirectionSink {
    /// Publish an output sample.
    fn publish(&mut self, sample: &Sample);
    /// Record an input sample as received (valid or not).
    fn record_input(&mut self, now_ns: u64, sample: &Sample);
    /// Record an output sample.
    fn record_output(&mut self, now_ns: u64, sample: &Sample);
    /// Report an event.
    fn event(&mut self, now_ns: u64, event: DirectionEvent);
    /// The time now on the clock of `now_ns`, read after a substitute is
    /// published, so the substitution delay includes the prediction and the
    /// publish. `None` (the default, for deterministic drivers) counts the
    /// delay up to the poll that found the miss.
    fn clock_ns(&mut self) -> Option<u64> {
        None
    }
}

/// Counters and histograms of one direction.
#[derive(Debug, Clone)]
pub struct DirectionMetrics {
    /// Samples received, valid or not, duplicates included.
    pub received: u64,
    /// Valid samples that arrived before their deadline.
    pub on_time: u64,
    /// Valid samples that arrived after their deadline (scored or not).
    pub late: u64,
    /// Late samples whose substitution was scored.
    pub late_scored: u64,
    /// Substituted samples published (predicted or held).
    pub substituted: u64,
    /// Of those, produced by the safety hold.
    pub held: u64,
    /// Real samples published.
    pub forwarded: u64,
    /// Duplicates dropped.
    pub duplicates: u64,
    /// Malformed samples by [`RejectReason::code`] − 1.
    pub malformed: [u64; 8],
    /// Output values clamped to the configured limit.
    pub clamped: u64,
    /// Predictor calls that failed.
    pub predictor_errors: u64,
    /// Sessions started.
    pub sessions: u64,
    /// Real sample: arrival to publication, ns.
    pub residence_ns: Histogram<u64>,
    /// Substitute: deadline to publication, ns.
    pub substitution_delay_ns: Histogram<u64>,
    /// In-order real sample: taken from the subscriber to published, ns
    /// (measured by the gateway around [`Direction::on_sample`]).
    pub forward_ns: Histogram<u64>,
}

impl DirectionMetrics {
    fn new() -> DirectionMetrics {
        let hist = || Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("static bounds");
        DirectionMetrics {
            received: 0,
            on_time: 0,
            late: 0,
            late_scored: 0,
            substituted: 0,
            held: 0,
            forwarded: 0,
            duplicates: 0,
            malformed: [0; 8],
            clamped: 0,
            predictor_errors: 0,
            sessions: 0,
            residence_ns: hist(),
            substitution_delay_ns: hist(),
            forward_ns: hist(),
        }
    }

    /// Substitutions whose true sample never arrived (so far).
    pub fn lost(&self) -> u64 {
        self.substituted.saturating_sub(self.late_scored)
    }

    /// Malformed samples, all reasons.
    pub fn malformed_total(&self) -> u64 {
        self.malformed.iter().sum()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OutStatus {
    Empty,
    Real,
    Substituted,
    Corrected,
}

#[derive(Debug, Clone, Copy)]
struct OutRecord {
    sequence: u64,
    status: OutStatus,
    values: [f64; MAX_CHANNELS],
    variance: [f64; MAX_CHANNELS],
}

const EMPTY_RECORD: OutRecord = OutRecord {
    sequence: u64::MAX,
    status: OutStatus::Empty,
    values: [0.0; MAX_CHANNELS],
    variance: [0.0; MAX_CHANNELS],
};

#[derive(Debug, Clone, Copy)]
struct Pending {
    sample: Sample,
    arrived_ns: u64,
}

#[derive(Debug, Clone, Copy)]
struct Hold {
    start_sequence: u64,
    values: [f64; MAX_CHANNELS],
}

#[derive(Debug, Clone, Copy)]
struct Session {
    anchor_sequence: u64,
    /// Earliest arrival-time offset: expected arrival of `s` is
    /// `anchor_ns + (s - anchor_sequence) · period`.
    anchor_ns: i128,
    window_min_ns: i128,
    window_count: u64,
    next_out: u64,
    last_arrival_ns: u64,
    last_source_ns: u64,
    last_source_sequence: u64,
    consecutive_substitutions: u32,
    hold: Option<Hold>,
    last_output: [f64; MAX_CHANNELS],
}

/// One direction of the gateway: sequence tracking, deadlines, substitution,
/// late-sample scoring, duplicate and reorder handling, and the safety hold.
///
/// Outputs leave strictly in sequence order, each sequence number once: a
/// sample that overtakes an earlier one waits (at most `reorder_capacity`
/// samples) until the earlier one arrives or its deadline passes. The deadline
/// of sequence `s` is `anchor + (s − s₀)·period + slack`, where the anchor is
/// the earliest arrival offset seen over a window of `anchor_window` arrivals,
/// so jitter only ever adds delay relative to the anchor.
///
/// The direction never reads a clock; every call passes `now_ns`, which makes
/// it deterministic under test.
pub struct Direction {
    params: DirectionParams,
    channels: usize,
    side: Side,
    force_channels: Vec<usize>,
    velocity_channels: Vec<usize>,
    predictor: Box<dyn Predictor>,
    session: Option<Session>,
    pending: Vec<Option<Pending>>,
    outputs: Vec<OutRecord>,
    metrics: DirectionMetrics,
    score: OnlineScore,
    mean: [f64; MAX_CHANNELS],
    variance: [f64; MAX_CHANNELS],
}

impl std::fmt::Debug for Direction {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Direction")
            .field("side", &self.side)
            .field("predictor", &self.predictor.id())
            .field("session", &self.session.is_some())
            .finish_non_exhaustive()
    }
}

impl Direction {
    /// A direction for `params.schema.side` that substitutes with `predictor`.
    pub fn new(params: DirectionParams, predictor: Box<dyn Predictor>) -> Direction {
        let channels = params.schema.len();
        let of_kind = |kind| {
            params
                .schema
                .channels
                .iter()
                .enumerate()
                .filter(|(_, c)| c.kind == kind)
                .map(|(i, _)| i)
                .collect::<Vec<_>>()
        };
        Direction {
            channels,
            side: params.schema.side,
            force_channels: of_kind(ChannelKind::Force),
            velocity_channels: of_kind(ChannelKind::Velocity),
            predictor,
            session: None,
            pending: vec![None; params.reorder_capacity.max(1)],
            outputs: vec![EMPTY_RECORD; params.score_window.max(1)],
            metrics: DirectionMetrics::new(),
            score: OnlineScore::new(&params.accuracy_range),
            mean: [0.0; MAX_CHANNELS],
            variance: [0.0; MAX_CHANNELS],
            params,
        }
    }

    /// The side this direction carries.
    pub fn side(&self) -> Side {
        self.side
    }

    /// Counters and histograms.
    pub fn metrics(&self) -> &DirectionMetrics {
        &self.metrics
    }

    /// Online accuracy of the substitutions scored so far.
    pub fn score(&self) -> &OnlineScore {
        &self.score
    }

    /// Records the gateway's measured receive-to-publish time of a sample
    /// that [`Direction::on_sample`] forwarded at once.
    pub fn record_forward_ns(&mut self, ns: u64) {
        self.metrics.forward_ns.saturating_record(ns.max(1));
    }

    /// The parameters.
    pub fn params(&self) -> &DirectionParams {
        &self.params
    }

    /// The predictor currently in use.
    pub fn predictor_id(&self) -> PredictorId {
        self.predictor.id()
    }

    /// Whether a stream is being tracked.
    pub fn is_active(&self) -> bool {
        self.session.is_some()
    }

    /// The next instant at which [`Direction::poll`] has work: the next
    /// deadline or the stream timeout, whichever comes first.
    pub fn next_wakeup_ns(&self) -> Option<u64> {
        let s = self.session.as_ref()?;
        let deadline = self.deadline_ns(s, s.next_out);
        let timeout = s
            .last_arrival_ns
            .saturating_add(self.params.stream_timeout_ns);
        Some(deadline.min(timeout))
    }

    fn deadline_ns(&self, s: &Session, sequence: u64) -> u64 {
        let offset = (i128::from(sequence) - i128::from(s.anchor_sequence))
            * i128::from(self.params.period_ns);
        let t = s.anchor_ns + offset + i128::from(self.params.slack_ns);
        t.clamp(0, i128::from(u64::MAX)) as u64
    }

    /// Swaps in a new predictor, replaying the recent outputs as its history
    /// so the stream continues without a cold start.
    pub fn replace_predictor(
        &mut self,
        mut predictor: Box<dyn Predictor>,
        now_ns: u64,
        sink: &mut impl DirectionSink,
    ) {
        predictor.reset();
        if let Some(s) = &self.session {
            let window = self.outputs.len() as u64;
            let first = s.next_out.saturating_sub(window).max(s.anchor_sequence);
            for seq in first..s.next_out {
                let rec = &self.outputs[(seq % window) as usize];
                if rec.sequence == seq && rec.status != OutStatus::Empty {
                    let _ = predictor.observe(seq, &rec.values[..self.channels]);
                }
            }
        }
        self.predictor = predictor;
        sink.event(
            now_ns,
            DirectionEvent::PredictorReloaded {
                predictor: self.predictor.id(),
            },
        );
    }

    /// Handles one received sample. A sample still queued when its deadline
    /// passed is accepted if its substitute has not been published yet, so
    /// drain the subscriber before calling [`Direction::poll`].
    pub fn on_sample(&mut self, now_ns: u64, sample: &Sample, sink: &mut impl DirectionSink) {
        self.metrics.received += 1;
        sink.record_input(now_ns, sample);
        if let Err(reject) = sample.validate(&self.params.schema) {
            self.count_malformed(reject.reason);
            return;
        }
        let seq = sample.sequence;
        let restart = match &self.session {
            None => Some(false),
            Some(s) => {
                let behind = s.next_out.saturating_sub(seq);
                let ahead = seq.saturating_sub(s.next_out);
                (behind > self.params.resync_gap || ahead > self.params.resync_gap).then_some(true)
            }
        };
        if let Some(resync) = restart {
            self.start_session(now_ns, seq, resync, sink);
        }
        let Some(s) = self.session.as_mut() else {
            return;
        };
        s.last_arrival_ns = now_ns;
        let offset = i128::from(now_ns)
            - (i128::from(seq) - i128::from(s.anchor_sequence)) * i128::from(self.params.period_ns);
        s.window_min_ns = s.window_min_ns.min(offset);
        s.anchor_ns = s.anchor_ns.min(offset);
        s.window_count += 1;
        if s.window_count >= self.params.anchor_window {
            s.anchor_ns = s.window_min_ns;
            s.window_min_ns = i128::MAX;
            s.window_count = 0;
        }

        if seq < s.next_out {
            self.on_behind(now_ns, sample, sink);
            return;
        }
        let cap = self.pending.len() as u64;
        if let Some(p) = &self.pending[(seq % cap) as usize]
            && p.sample.sequence == seq
        {
            self.metrics.duplicates += 1;
            return;
        }
        self.metrics.on_time += 1;
        // A sample too far ahead for the reorder buffer forces the earlier
        // gaps to be substituted now rather than overwrite held samples.
        while let Some(s) = &self.session
            && seq >= s.next_out + cap
        {
            let next = s.next_out;
            self.substitute(now_ns, next, sink);
        }
        self.pending[(seq % cap) as usize] = Some(Pending {
            sample: *sample,
            arrived_ns: now_ns,
        });
        self.release(now_ns, sink);
    }

    /// Resolves every deadline that has passed by `now_ns` and detects a lost
    /// stream.
    pub fn poll(&mut self, now_ns: u64, sink: &mut impl DirectionSink) {
        loop {
            let Some(s) = &self.session else { return };
            if now_ns.saturating_sub(s.last_arrival_ns) > self.params.stream_timeout_ns {
                let last_sequence = s.next_out.saturating_sub(1);
                self.session = None;
                self.pending.iter_mut().for_each(|p| *p = None);
                sink.event(now_ns, DirectionEvent::StreamLost { last_sequence });
                return;
            }
            let next = s.next_out;
            let deadline = self.deadline_ns(s, next);
            if now_ns < deadline {
                return;
            }
            self.substitute(now_ns, next, sink);
            let published_ns = sink.clock_ns().unwrap_or(now_ns);
            self.metrics
                .substitution_delay_ns
                .saturating_record(published_ns.saturating_sub(deadline).max(1));
            self.release(now_ns, sink);
        }
    }

    fn count_malformed(&mut self, reason: RejectReason) {
        let code =
            usize::from(reason.code().saturating_sub(1)).min(self.metrics.malformed.len() - 1);
        self.metrics.malformed[code] += 1;
    }

    fn start_session(
        &mut self,
        now_ns: u64,
        seq: u64,
        resync: bool,
        sink: &mut impl DirectionSink,
    ) {
        self.predictor.reset();
        self.pending.iter_mut().for_each(|p| *p = None);
        self.outputs.iter_mut().for_each(|r| *r = EMPTY_RECORD);
        self.session = Some(Session {
            anchor_sequence: seq,
            anchor_ns: i128::from(now_ns),
            window_min_ns: i128::MAX,
            window_count: 0,
            next_out: seq,
            last_arrival_ns: now_ns,
            last_source_ns: 0,
            last_source_sequence: seq,
            consecutive_substitutions: 0,
            hold: None,
            last_output: [0.0; MAX_CHANNELS],
        });
        self.metrics.sessions += 1;
        sink.event(
            now_ns,
            DirectionEvent::SessionStart {
                sequence: seq,
                resync,
            },
        );
    }

    fn on_behind(&mut self, now_ns: u64, sample: &Sample, sink: &mut impl DirectionSink) {
        let seq = sample.sequence;
        let window = self.outputs.len() as u64;
        let rec = &mut self.outputs[(seq % window) as usize];
        if rec.sequence != seq {
            // Older than the scoring window (or before the session): late but unscorable.
            self.metrics.late += 1;
            return;
        }
        match rec.status {
            OutStatus::Real | OutStatus::Corrected | OutStatus::Empty => {
                self.metrics.duplicates += 1;
            }
            OutStatus::Substituted => {
                self.metrics.late += 1;
                self.metrics.late_scored += 1;
                rec.status = OutStatus::Corrected;
                let (values, variance) = (rec.values, rec.variance);
                self.score.score(&values, &variance, sample.values());
                if self.predictor.correct(seq, sample.values()).is_err() {
                    self.metrics.predictor_errors += 1;
                }
                if self.params.predict_ahead {
                    // The correction invalidated the forecast computed
                    // ahead (a window network re-runs on the corrected
                    // history); recompute it now, in the slack, rather than
                    // at the next miss: in the gateway bench, misses after a
                    // late sample were the p99 of deadline -> substitute.
                    let _ = self.predictor.prepare();
                }
                if self.params.forward_late {
                    let mut out = *sample;
                    out.flags = SampleFlags::REAL.bits() | SampleFlags::LATE.bits();
                    out.predictor = PredictorId::None as u8;
                    out.variance = [0.0; MAX_CHANNELS];
                    self.clamp(&mut out.values);
                    sink.publish(&out);
                    sink.record_output(now_ns, &out);
                }
            }
        }
    }

    fn release(&mut self, now_ns: u64, sink: &mut impl DirectionSink) {
        let cap = self.pending.len() as u64;
        let mut forwarded = false;
        while let Some(s) = &self.session {
            let next = s.next_out;
            let slot = (next % cap) as usize;
            match self.pending[slot] {
                Some(p) if p.sample.sequence == next => {
                    self.pending[slot] = None;
                    self.forward(now_ns, &p, sink);
                    forwarded = true;
                }
                _ => break,
            }
        }
        if forwarded && self.params.predict_ahead {
            // In the slack before the next deadline, compute the prediction
            // a miss would publish, so that the miss costs a copy. A failure
            // here resurfaces (and is counted) at the miss itself.
            let _ = self.predictor.prepare();
        }
    }

    fn forward(&mut self, now_ns: u64, p: &Pending, sink: &mut impl DirectionSink) {
        let seq = p.sample.sequence;
        let mut out = p.sample;
        out.flags = SampleFlags::REAL.bits();
        out.predictor = PredictorId::None as u8;
        out.variance = [0.0; MAX_CHANNELS];
        out.values[self.channels..].fill(0.0);
        self.clamp(&mut out.values);
        let s = self
            .session
            .as_mut()
            .expect("forward runs inside a session");
        if s.hold.take().is_some() {
            sink.event(now_ns, DirectionEvent::SafetyReleased { sequence: seq });
        }
        s.consecutive_substitutions = 0;
        s.last_source_ns = out.source_time_ns;
        s.last_source_sequence = seq;
        s.last_output = out.values;
        s.next_out = seq + 1;
        sink.publish(&out);
        // After publishing: the predictor's update is off the forwarding path.
        self.observe_real(seq, p.sample.values());
        sink.record_output(now_ns, &out);
        self.metrics.forwarded += 1;
        self.metrics
            .residence_ns
            .saturating_record(now_ns.saturating_sub(p.arrived_ns).max(1));
        self.store(seq, OutStatus::Real, &out);
    }

    /// Feeds a forwarded real sample to the predictor. A predictor whose
    /// history fell out of step with the stream (a prediction it could not
    /// make leaves a hole) restarts from this sample rather than refusing
    /// every later one.
    fn observe_real(&mut self, seq: u64, values: &[f64]) {
        match self.predictor.observe(seq, values) {
            Ok(()) => {}
            Err(PredictError::SequenceGap { .. } | PredictError::StaleSequence { .. }) => {
                self.metrics.predictor_errors += 1;
                self.predictor.reset();
                if self.predictor.observe(seq, values).is_err() {
                    self.metrics.predictor_errors += 1;
                }
            }
            Err(_) => self.metrics.predictor_errors += 1,
        }
    }

    #[allow(clippy::field_reassign_with_default)]
    fn substitute(&mut self, now_ns: u64, seq: u64, sink: &mut impl DirectionSink) {
        let n = self.channels;
        let predicted =
            self.predictor
                .predict_next(seq, &mut self.mean[..n], &mut self.variance[..n]);
        let source = self.predictor.id();
        let s = self
            .session
            .as_mut()
            .expect("substitute runs inside a session");
        s.consecutive_substitutions = s.consecutive_substitutions.saturating_add(1);
        let trip = if predicted.is_err() {
            self.metrics.predictor_errors += 1;
            Some(SafetyReason::PredictorFailed)
        } else if s.consecutive_substitutions > self.params.max_predictions {
            Some(SafetyReason::TooManyPredictions)
        } else if self.variance[..n]
            .iter()
            .any(|v| v.is_nan() || *v > self.params.variance_limit)
        {
            Some(SafetyReason::UncertaintyGate)
        } else {
            None
        };
        if let (Some(reason), None) = (trip, &s.hold) {
            s.hold = Some(Hold {
                start_sequence: seq,
                values: s.last_output,
            });
            sink.event(
                now_ns,
                DirectionEvent::SafetyEngaged {
                    sequence: seq,
                    reason,
                },
            );
        }

        let mut out = Sample::default();
        out.version = WIRE_VERSION;
        out.side = self.side.as_u8();
        out.channel_count = n as u32;
        out.sequence = seq;
        out.source_time_ns = s
            .last_source_ns
            .saturating_add(seq.saturating_sub(s.last_source_sequence) * self.params.period_ns);
        if let Some(hold) = &s.hold {
            let k = seq - hold.start_sequence;
            let elapsed = k.saturating_mul(self.params.period_ns) as f64;
            let ramp = self.params.force_ramp_ns.max(1) as f64;
            let factor = (1.0 - elapsed / ramp).max(0.0);
            out.values = hold.values;
            for &c in &self.velocity_channels {
                out.values[c] = 0.0;
            }
            for &c in &self.force_channels {
                out.values[c] *= factor;
            }
            out.flags = SampleFlags::PREDICTED.bits() | SampleFlags::HELD.bits();
            if factor < 1.0 {
                out.flags |= SampleFlags::DECAYED.bits();
            }
            out.predictor = PredictorId::Hold as u8;
            self.metrics.held += 1;
        } else {
            out.values[..n].copy_from_slice(&self.mean[..n]);
            out.variance[..n].copy_from_slice(&self.variance[..n]);
            out.flags = SampleFlags::PREDICTED.bits();
            out.predictor = source as u8;
        }
        self.clamp(&mut out.values);
        let s = self
            .session
            .as_mut()
            .expect("substitute runs inside a session");
        s.last_output = out.values;
        s.next_out = seq + 1;
        sink.publish(&out);
        sink.record_output(now_ns, &out);
        self.metrics.substituted += 1;
        self.store(seq, OutStatus::Substituted, &out);
    }

    fn clamp(&mut self, values: &mut [f64; MAX_CHANNELS]) {
        for (v, limit) in values.iter_mut().zip(&self.params.output_limit) {
            if v.abs() > *limit {
                *v = v.clamp(-limit, *limit);
                self.metrics.clamped += 1;
            }
        }
    }

    fn store(&mut self, seq: u64, status: OutStatus, out: &Sample) {
        let window = self.outputs.len() as u64;
        self.outputs[(seq % window) as usize] = OutRecord {
            sequence: seq,
            status,
            values: out.values,
            variance: out.variance,
        };
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use tactile_predictor::LinearExtrapolation;

    #[derive(Default)]
    struct Collect {
        out: Vec<Sample>,
        events: Vec<DirectionEvent>,
    }

    impl DirectionSink for Collect {
        fn publish(&mut self, s: &Sample) {
            self.out.push(*s);
        }
        fn record_input(&mut self, _: u64, _: &Sample) {}
        fn record_output(&mut self, _: u64, _: &Sample) {}
        fn event(&mut self, _: u64, e: DirectionEvent) {
            self.events.push(e);
        }
    }

    const MS: u64 = 1_000_000;

    fn params(max_predictions: u32) -> DirectionParams {
        let schema = Schema::paper_default(Side::Operator);
        let n = schema.len();
        DirectionParams {
            period_ns: MS,
            slack_ns: MS / 2,
            stream_timeout_ns: 1000 * MS,
            reorder_capacity: 16,
            score_window: 256,
            forward_late: false,
            predict_ahead: true,
            resync_gap: 1000,
            anchor_window: 100,
            max_predictions,
            variance_limit: 1e9,
            force_ramp_ns: 10 * MS,
            output_limit: schema.channels.iter().map(|c| c.limit).collect(),
            accuracy_range: vec![1.0; n],
            schema,
        }
    }

    fn real(seq: u64) -> Sample {
        let v: Vec<f64> = (0..9).map(|c| 0.01 * (seq as f64 + c as f64)).collect();
        Sample::real(Side::Operator, seq, seq * MS, &v).expect("sample")
    }

    fn direction(max_predictions: u32) -> Direction {
        Direction::new(
            params(max_predictions),
            Box::new(LinearExtrapolation::new(9, 32).unwrap()),
        )
    }

    /// Feeds arrivals (time, sample) in time order, polling in between.
    fn drive(d: &mut Direction, mut arrivals: Vec<(u64, Sample)>, end_ns: u64) -> Collect {
        arrivals.sort_by_key(|a| a.0);
        let mut sink = Collect::default();
        for (t, s) in arrivals {
            d.poll(t, &mut sink);
            d.on_sample(t, &s, &mut sink);
        }
        d.poll(end_ns, &mut sink);
        sink
    }

    #[test]
    fn a_missing_sample_is_predicted_at_its_deadline_and_its_late_truth_scored() {
        let mut d = direction(50);
        // Four on time (the line's variance needs three real samples), the
        // fifth a millisecond and a half late, the sixth on time.
        let mut arrivals: Vec<(u64, Sample)> = (0..4).map(|k| (k * MS, real(k))).collect();
        arrivals.extend([(6 * MS, real(4)), (5 * MS, real(5))]);
        let sink = drive(&mut d, arrivals, 6 * MS + MS / 4);
        let seqs: Vec<u64> = sink.out.iter().map(|s| s.sequence).collect();
        assert_eq!(seqs, [0, 1, 2, 3, 4, 5]);
        assert!(sink.out[4].sample_flags().contains(SampleFlags::PREDICTED));
        assert_eq!(sink.out[4].predictor, PredictorId::Linear as u8);
        // The samples lie on a line: the prediction is exact.
        assert!((sink.out[4].values[0] - real(4).values[0]).abs() < 1e-12);
        assert_eq!(d.metrics().late_scored, 1);
        assert_eq!(d.score().channels()[0].count, 1);
    }

    /// Linear extrapolation that logs the calls the direction makes.
    struct Logged {
        inner: LinearExtrapolation,
        log: std::sync::Arc<std::sync::Mutex<Vec<&'static str>>>,
    }

    impl Logged {
        fn note(&self, call: &'static str) {
            self.log.lock().expect("log").push(call);
        }
    }

    impl Predictor for Logged {
        fn id(&self) -> PredictorId {
            self.inner.id()
        }
        fn channels(&self) -> usize {
            self.inner.channels()
        }
        fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
            self.note("observe");
            self.inner.observe(seq, values)
        }
        fn predict_next(
            &mut self,
            seq: u64,
            mean: &mut [f64],
            variance: &mut [f64],
        ) -> Result<(), PredictError> {
            self.note("predict");
            self.inner.predict_next(seq, mean, variance)
        }
        fn forecast(
            &mut self,
            steps: usize,
            mean: &mut [f64],
            variance: &mut [f64],
        ) -> Result<(), PredictError> {
            self.inner.forecast(steps, mean, variance)
        }
        fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
            self.note("correct");
            self.inner.correct(seq, values)
        }
        fn prepare(&mut self) -> Result<(), PredictError> {
            self.note("prepare");
            self.inner.prepare()
        }
        fn reset(&mut self) {
            self.inner.reset();
        }
    }

    #[test]
    fn with_predict_ahead_the_forecast_is_prepared_again_after_a_late_correction() {
        let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let predictor = Logged {
            inner: LinearExtrapolation::new(9, 32).unwrap(),
            log: log.clone(),
        };
        let mut d = Direction::new(params(50), Box::new(predictor));
        // Sample 4 misses its deadline and arrives before sample 5.
        let mut arrivals: Vec<(u64, Sample)> = (0..4).map(|k| (k * MS, real(k))).collect();
        arrivals.extend([(5 * MS - MS / 4, real(4)), (5 * MS, real(5))]);
        drive(&mut d, arrivals, 5 * MS + MS / 4);
        let calls = log.lock().expect("log").clone();
        let corrected = calls
            .iter()
            .position(|c| *c == "correct")
            .expect("corrected");
        assert_eq!(calls[..corrected].last(), Some(&"predict"), "{calls:?}");
        assert_eq!(calls.get(corrected + 1), Some(&"prepare"), "{calls:?}");
        // Every forward is followed by a prepare as well.
        for (i, c) in calls.iter().enumerate() {
            if *c == "observe" {
                assert_eq!(calls.get(i + 1), Some(&"prepare"), "{calls:?}");
            }
        }
    }

    #[test]
    fn an_overtaking_sample_waits_for_the_earlier_one() {
        // Overtaking is tolerated when the slack exceeds a period.
        let mut p = params(50);
        p.slack_ns = 2 * MS;
        let mut d = Direction::new(p, Box::new(LinearExtrapolation::new(9, 32).unwrap()));
        let arrivals = vec![
            (0, real(0)),
            (2 * MS + 100, real(2)),
            (2 * MS + 200, real(1)),
        ];
        let sink = drive(&mut d, arrivals, 2 * MS + 300);
        let seqs: Vec<u64> = sink.out.iter().map(|s| s.sequence).collect();
        assert_eq!(seqs, [0, 1, 2]);
        assert!(
            sink.out
                .iter()
                .all(|s| s.sample_flags().contains(SampleFlags::REAL))
        );
    }

    #[test]
    fn duplicates_and_malformed_samples_are_dropped_and_counted() {
        let mut d = direction(50);
        let mut bad = real(2);
        bad.values[3] = f64::NAN;
        let arrivals = vec![(0, real(0)), (10, real(0)), (MS, real(1)), (2 * MS, bad)];
        let sink = drive(&mut d, arrivals, 2 * MS + MS / 2);
        assert_eq!(d.metrics().duplicates, 1);
        assert_eq!(d.metrics().malformed_total(), 1);
        assert_eq!(sink.out.len(), 3);
        assert!(sink.out[2].sample_flags().contains(SampleFlags::PREDICTED));
        assert!(
            sink.out
                .iter()
                .all(|s| s.values().iter().all(|v| v.is_finite()))
        );
    }

    #[test]
    fn the_safety_hold_keeps_position_and_ramps_force_to_zero() {
        let mut d = direction(3);
        let mut sink = Collect::default();
        for k in 0..4 {
            d.on_sample(k * MS, &real(k), &mut sink);
        }
        d.poll(24 * MS, &mut sink);
        let held: Vec<&Sample> = sink
            .out
            .iter()
            .filter(|s| s.predictor == PredictorId::Hold as u8)
            .collect();
        assert!(!held.is_empty());
        assert!(sink.events.iter().any(|e| matches!(
            e,
            DirectionEvent::SafetyEngaged {
                reason: SafetyReason::TooManyPredictions,
                ..
            }
        )));
        let last = sink.out.last().expect("outputs");
        assert!(
            last.sample_flags().contains(SampleFlags::HELD)
                && last.sample_flags().contains(SampleFlags::DECAYED)
        );
        assert_eq!(
            &last.values[6..9],
            &[0.0, 0.0, 0.0],
            "force ramped to zero after the ramp time"
        );
        assert_eq!(
            &last.values[3..6],
            &[0.0, 0.0, 0.0],
            "velocity held at zero"
        );
        assert_eq!(last.values[0], held[0].values[0], "position held");
    }

    proptest! {
        /// Whatever the loss, jitter, duplication and corruption, the output
        /// is every sequence number from the first, once, in order, each
        /// either real (with the sent values) or predicted.
        #[test]
        fn outputs_are_consecutive_and_unique(
            fates in proptest::collection::vec((0u8..10, 0u64..3_000_000, any::<bool>()), 20..300)
        ) {
            let mut d = direction(20);
            let mut arrivals = vec![(0u64, real(0))];
            for (k, (fate, delay, dup)) in fates.iter().enumerate() {
                let seq = k as u64 + 1;
                let t = seq * MS + delay;
                match fate {
                    0 | 1 => {}
                    2 => {
                        let mut bad = real(seq);
                        bad.values[0] = f64::INFINITY;
                        arrivals.push((t, bad));
                    }
                    _ => {
                        arrivals.push((t, real(seq)));
                        if *dup {
                            arrivals.push((t + 1000, real(seq)));
                        }
                    }
                }
            }
            let last = fates.len() as u64;
            let sink = drive(&mut d, arrivals, (last + 10) * MS);
            let seqs: Vec<u64> = sink.out.iter().map(|s| s.sequence).collect();
            let expected: Vec<u64> = (0..seqs.len() as u64).collect();
            prop_assert_eq!(seqs, expected);
            prop_assert!(sink.out.len() as u64 > last);
            for s in &sink.out {
                let f = s.sample_flags();
                prop_assert!(f.contains(SampleFlags::REAL) ^ f.contains(SampleFlags::PREDICTED));
                if f.contains(SampleFlags::REAL) {
                    let sent = real(s.sequence);
                    prop_assert_eq!(s.values(), sent.values());
                }
            }
            let m = d.metrics();
            prop_assert_eq!(m.forwarded + m.substituted, sink.out.len() as u64);
            prop_assert!(m.late_scored <= m.substituted);
        }
    }
}
