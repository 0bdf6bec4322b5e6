//! One direction of the gateway: sequence tracking, deadlines, substitution,
//! late-sample scoring, duplicate and reorder handling, and the safety hold.

mod gate;
mod reorder;
mod replay;
mod safety;
#[cfg(test)]
mod safety_tests;
mod schedule;
mod score_window;
mod substitute;
#[cfg(test)]
mod tests;

use hdrhistogram::Histogram;

use tactile_predictor::{PredictError, Predictor};
use tactile_signal::{
    ChannelKind, MAX_CHANNELS, PredictorId, RejectReason, Sample, SampleFlags, Schema, Side,
};

use crate::counters::DirectionCounters;
use crate::score::OnlineScore;
pub use gate::Envelope;
use reorder::{Pending, ReorderBuffer};
pub use replay::{Replay, SWAP_CATCH_UP};
use safety::{Budget, Hold, Release};
pub use safety::{SafetyParams, SafetyReason};
use schedule::ArrivalSchedule;
use score_window::{OutStatus, ScoreWindow};

/// The `[gateway]` settings every stream shares, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamParams {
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
}

/// The parameters of one direction, already validated.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionParams {
    /// The side whose samples flow through this direction.
    pub schema: Schema,
    /// Deadlines, reordering, scoring.
    pub stream: StreamParams,
    /// The safety hold and output limits.
    pub safety: SafetyParams,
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
    /// No sample for the stream timeout: a final sample in the safe state
    /// (position held, velocity and force zero, `HELD | DECAYED`) was
    /// published and substitution stopped.
    StreamLost {
        /// Sequence of the final safe sample.
        last_sequence: u64,
    },
    /// The safety hold engaged.
    SafetyEngaged {
        /// First held sequence.
        sequence: u64,
        /// Why.
        reason: SafetyReason,
    },
    /// A real sample ended the safety hold; the output ramps back to the stream.
    SafetyReleased {
        /// The real sample's sequence.
        sequence: u64,
    },
    /// Input samples are being rejected: sent at the first rejection, then
    /// at most once per [`REJECT_REPORT_NS`] while rejections go on, so a
    /// stream that is being refused (a peer on another schema, say) is
    /// reported at once with its reason rather than only counted.
    Rejecting {
        /// Why the latest one was rejected.
        reason: RejectReason,
        /// Rejections since the previous report, this one included.
        rejected: u64,
        /// Samples received since the previous report.
        received: u64,
    },
    /// New predictors were swapped in.
    PredictorReloaded {
        /// Which predictor now leads.
        predictor: PredictorId,
    },
}

/// The shortest interval between two [`DirectionEvent::Rejecting`] reports.
pub const REJECT_REPORT_NS: u64 = 1_000_000_000;

/// Rejections since the last [`DirectionEvent::Rejecting`].
#[derive(Debug, Default)]
struct RejectReport {
    last_ns: Option<u64>,
    rejected: u64,
    received_at_last: u64,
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
    /// Event counters.
    pub counters: DirectionCounters,
    /// Real sample: arrival to publication, ns.
    pub residence_ns: Histogram<u64>,
    /// Substitute: deadline to publication, ns.
    pub substitution_delay_ns: Histogram<u64>,
    /// The same, since the last stats snapshot
    /// ([`Direction::start_stats_interval`]): a long run's figures per
    /// interval, which the cumulative histogram cannot give.
    pub interval_substitution_delay_ns: Histogram<u64>,
    /// In-order real sample: taken from the subscriber to published, ns
    /// (measured by the gateway around [`Direction::on_sample`]).
    pub forward_ns: Histogram<u64>,
}

impl DirectionMetrics {
    fn new() -> DirectionMetrics {
        let hist = || Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("static bounds");
        DirectionMetrics {
            counters: DirectionCounters::default(),
            residence_ns: hist(),
            substitution_delay_ns: hist(),
            interval_substitution_delay_ns: hist(),
            forward_ns: hist(),
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Session {
    schedule: ArrivalSchedule,
    next_out: u64,
    last_arrival_ns: u64,
    last_source_ns: u64,
    last_source_sequence: u64,
    budget: Budget,
    hold: Option<Hold>,
    release: Option<Release>,
    /// The real sample published as `next_out − 1`, if that one was real:
    /// the reference of the next real sample's step check.
    last_real: Option<(u64, [f64; MAX_CHANNELS])>,
    /// The last real sample forwarded in the session: what a zero-order
    /// hold would publish at a miss, scored beside each substitute.
    zoh: Option<[f64; MAX_CHANNELS]>,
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
/// Every output, real, predicted, held or late, leaves through one gate
/// (the envelope of [`SafetyParams::envelope`]): no value published is
/// non-finite, outside its bounds or further than one step from the
/// previous output. A stream that stays silent for the stream timeout ends
/// with one sample in the safe state.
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
    pending: ReorderBuffer,
    outputs: ScoreWindow,
    metrics: DirectionMetrics,
    score: OnlineScore,
    mean: [f64; MAX_CHANNELS],
    variance: [f64; MAX_CHANNELS],
    /// The last output published, in any session: the gate's reference.
    last_output: Option<[f64; MAX_CHANNELS]>,
    /// Sequence number and source time of the last output published in
    /// order (a `LATE` truth aside), in any session.
    last_published: Option<(u64, u64)>,
    rejects: RejectReport,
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
            pending: ReorderBuffer::new(params.stream.reorder_capacity),
            outputs: ScoreWindow::new(params.stream.score_window),
            metrics: DirectionMetrics::new(),
            score: OnlineScore::new(&params.accuracy_range),
            mean: [0.0; MAX_CHANNELS],
            variance: [0.0; MAX_CHANNELS],
            last_output: None,
            last_published: None,
            rejects: RejectReport::default(),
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

    /// Starts a new stats interval: the interval histograms restart empty.
    pub fn start_stats_interval(&mut self) {
        self.metrics.interval_substitution_delay_ns.reset();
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

    /// Hands the predictor's queued work over ([`Predictor::flush`]: a
    /// predictor thread is woken here). Call it once the samples of a
    /// round of [`Direction::on_sample`] and [`Direction::poll`] are
    /// published, so that no wake-up stands before an output.
    pub fn flush_predictor(&mut self) {
        self.predictor.flush();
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
        Some(deadline.min(self.lost_ns(s)))
    }

    fn deadline_ns(&self, s: &Session, sequence: u64) -> u64 {
        let stream = &self.params.stream;
        s.schedule
            .deadline_ns(sequence, stream.period_ns, stream.slack_ns)
    }

    /// When the session's stream counts as lost without a further arrival.
    fn lost_ns(&self, s: &Session) -> u64 {
        s.last_arrival_ns
            .saturating_add(self.params.stream.stream_timeout_ns)
    }

    /// Handles one received sample. A sample still queued when its deadline
    /// passed is accepted if its substitute has not been published yet, so
    /// drain the subscriber before calling [`Direction::poll`].
    pub fn on_sample(&mut self, now_ns: u64, sample: &Sample, sink: &mut impl DirectionSink) {
        self.metrics.counters.received += 1;
        sink.record_input(now_ns, sample);
        if let Err(reject) = sample.validate(&self.params.schema) {
            self.reject(now_ns, reject.reason, sink);
            return;
        }
        let envelope = &self.params.safety.envelope;
        if let Some(channel) = gate::outside(envelope, sample.values(), None) {
            let reason = RejectReason::OutsideEnvelope {
                channel: channel as u8,
            };
            self.reject(now_ns, reason, sink);
            return;
        }
        let seq = sample.sequence;
        let stream = &self.params.stream;
        let restart = match &self.session {
            None if self.delivered_before(sample) => {
                // The lost stream's own samples, arriving after it was
                // declared lost (a stalled sender catching up): their
                // sequence numbers were published already, as substitutes
                // and the final safe sample. Late, not a new session.
                self.metrics.counters.late += 1;
                return;
            }
            None => Some(false),
            Some(s) => schedule::is_resync(s.next_out, seq, stream.resync_gap).then_some(true),
        };
        if let Some(resync) = restart {
            self.start_session(now_ns, seq, resync, sink);
        }
        let stream = &self.params.stream;
        let Some(s) = self.session.as_mut() else {
            return;
        };
        s.last_arrival_ns = now_ns;
        s.schedule
            .observe(seq, now_ns, stream.period_ns, stream.anchor_window);

        if seq < s.next_out {
            self.on_behind(now_ns, sample, sink);
            return;
        }
        if self.pending.holds(seq) {
            self.metrics.counters.duplicates += 1;
            return;
        }
        self.metrics.counters.on_time += 1;
        // A sample too far ahead for the reorder buffer forces the earlier
        // sequence numbers out now (waiting real samples forwarded, gaps
        // substituted) rather than overwrite held samples. `seq ≥ next_out`
        // here and stays so: the difference cannot wrap.
        let cap = self.pending.capacity();
        while let Some(s) = &self.session
            && seq - s.next_out >= cap
        {
            let next = s.next_out;
            match self.pending.take(next) {
                Some(p) => self.forward(now_ns, &p, sink),
                None => self.substitute(now_ns, next, sink),
            }
        }
        self.pending.insert(Pending {
            sample: *sample,
            arrived_ns: now_ns,
        });
        self.release(now_ns, sink);
    }

    /// Resolves every deadline that has passed by `now_ns` and detects a lost
    /// stream. Deadlines due before the stream counts as lost are resolved
    /// first, so a sample waiting in the reorder buffer is still forwarded.
    pub fn poll(&mut self, now_ns: u64, sink: &mut impl DirectionSink) {
        loop {
            let Some(s) = &self.session else { return };
            let next = s.next_out;
            let deadline = self.deadline_ns(s, next);
            let lost_ns = self.lost_ns(s);
            if deadline <= now_ns && deadline <= lost_ns {
                self.substitute(now_ns, next, sink);
                let published_ns = sink.clock_ns().unwrap_or(now_ns);
                let delay = published_ns.saturating_sub(deadline).max(1);
                self.metrics.substitution_delay_ns.saturating_record(delay);
                self.metrics
                    .interval_substitution_delay_ns
                    .saturating_record(delay);
                self.release(now_ns, sink);
            } else if now_ns > lost_ns {
                self.end_stream(now_ns, sink);
                return;
            } else {
                return;
            }
        }
    }

    /// Whether `sample`'s sequence number was published before (in a session
    /// that has ended), by the same stream: not too far behind the last one
    /// published, and produced no later than the time that last output
    /// stood for. A restarted sender starting again lower down has a later
    /// source time and begins a new session.
    fn delivered_before(&self, sample: &Sample) -> bool {
        self.last_published.is_some_and(|(seq, source_ns)| {
            sample.sequence <= seq
                && seq - sample.sequence <= self.params.stream.resync_gap
                && sample.source_time_ns <= source_ns
        })
    }

    /// Counts a rejected input and reports it when a report is due.
    fn reject(&mut self, now_ns: u64, reason: RejectReason, sink: &mut impl DirectionSink) {
        let counters = &mut self.metrics.counters;
        counters.count_malformed(reason);
        let r = &mut self.rejects;
        r.rejected += 1;
        if r.last_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= REJECT_REPORT_NS)
        {
            let event = DirectionEvent::Rejecting {
                reason,
                rejected: r.rejected,
                received: counters.received - r.received_at_last,
            };
            r.last_ns = Some(now_ns);
            r.rejected = 0;
            r.received_at_last = counters.received;
            sink.event(now_ns, event);
        }
    }

    fn start_session(
        &mut self,
        now_ns: u64,
        seq: u64,
        resync: bool,
        sink: &mut impl DirectionSink,
    ) {
        self.predictor.reset();
        self.pending.clear();
        self.outputs.clear();
        self.session = Some(Session {
            schedule: ArrivalSchedule::start(seq, now_ns),
            next_out: seq,
            last_arrival_ns: now_ns,
            last_source_ns: 0,
            last_source_sequence: seq,
            budget: Budget::default(),
            hold: None,
            release: None,
            last_real: None,
            zoh: None,
        });
        self.metrics.counters.sessions += 1;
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
        let counters = &mut self.metrics.counters;
        let Some(rec) = self.outputs.get_mut(seq) else {
            // Older than the scoring window (or before the session): late but unscorable.
            counters.late += 1;
            return;
        };
        match rec.status {
            OutStatus::Real | OutStatus::Corrected | OutStatus::Empty => {
                counters.duplicates += 1;
            }
            OutStatus::Substituted => {
                counters.late += 1;
                counters.late_scored += 1;
                rec.status = OutStatus::Corrected;
                let (values, variance, hold) = (rec.values, rec.variance, rec.hold);
                self.score.score(&values, &variance, &hold, sample.values());
                if self.predictor.correct(seq, sample.values()).is_err() {
                    counters.predictor_errors += 1;
                }
                if self.params.stream.predict_ahead {
                    // The correction invalidated the forecast computed
                    // ahead (a window network re-runs on the corrected
                    // history); recompute it now, in the slack, rather than
                    // at the next miss, which would otherwise pay for it.
                    let _ = self.predictor.prepare();
                }
                if self.params.stream.forward_late {
                    let mut out = *sample;
                    out.flags = SampleFlags::REAL.bits() | SampleFlags::LATE.bits();
                    out.predictor = PredictorId::None as u8;
                    out.variance = [0.0; MAX_CHANNELS];
                    self.emit(now_ns, &mut out, sink);
                }
            }
        }
    }

    fn release(&mut self, now_ns: u64, sink: &mut impl DirectionSink) {
        let mut forwarded = false;
        while let Some(s) = &self.session
            && let Some(p) = self.pending.take(s.next_out)
        {
            self.forward(now_ns, &p, sink);
            forwarded = true;
        }
        if forwarded && self.params.stream.predict_ahead {
            // In the slack before the next deadline, compute the prediction
            // a miss would publish, so that the miss costs a copy. A failure
            // here resurfaces (and is counted) at the miss itself.
            let _ = self.predictor.prepare();
        }
    }

    /// Publishes real sample `p` (its turn has come), or, when it steps
    /// outside the envelope, counts it malformed and substitutes it.
    fn forward(&mut self, now_ns: u64, p: &Pending, sink: &mut impl DirectionSink) {
        let seq = p.sample.sequence;
        let Some(s) = self.session.as_mut() else {
            return;
        };
        let previous_real = s
            .last_real
            .filter(|(q, _)| q.checked_add(1) == Some(seq))
            .map(|(_, v)| v);
        let envelope = &self.params.safety.envelope;
        if let Some(channel) = gate::outside(envelope, p.sample.values(), previous_real.as_ref()) {
            let reason = RejectReason::OutsideEnvelope {
                channel: channel as u8,
            };
            self.reject(now_ns, reason, sink);
            self.substitute(now_ns, seq, sink);
            return;
        }
        let mut out = p.sample;
        out.flags = SampleFlags::REAL.bits();
        out.predictor = PredictorId::None as u8;
        out.variance = [0.0; MAX_CHANNELS];
        out.values[self.channels..].fill(0.0);
        let (stream, safety) = (&self.params.stream, &self.params.safety);
        if s.hold.take().is_some() {
            s.release = Some(Release {
                start_sequence: seq,
                from: self.last_output.unwrap_or(out.values),
            });
            sink.event(now_ns, DirectionEvent::SafetyReleased { sequence: seq });
        }
        if let Some(r) = s.release {
            if r.blend(
                seq,
                stream.period_ns,
                safety.release_ramp_ns,
                &mut out.values,
            ) {
                s.release = None;
            } else {
                out.flags |= SampleFlags::DECAYED.bits();
            }
        }
        s.budget.real(safety.max_predictions);
        s.last_source_ns = out.source_time_ns;
        s.last_source_sequence = seq;
        s.last_real = Some((seq, p.sample.values));
        s.zoh = Some(p.sample.values);
        s.next_out = seq + 1;
        self.emit(now_ns, &mut out, sink);
        // After publishing: the predictor's update is off the forwarding path.
        self.observe_real(seq, p.sample.values());
        self.metrics.counters.forwarded += 1;
        self.metrics
            .residence_ns
            .saturating_record(now_ns.saturating_sub(p.arrived_ns).max(1));
        self.outputs.store(seq, OutStatus::Real, &out, &out.values);
    }

    /// The one way out: the envelope gate, then the wire and the recording.
    /// A real sample the gate had to change is flagged `DECAYED`: what the
    /// receiver gets is no longer the measured value.
    fn emit(&mut self, now_ns: u64, out: &mut Sample, sink: &mut impl DirectionSink) {
        let envelope = &self.params.safety.envelope;
        let gated = gate::gate(
            envelope,
            self.last_output.as_ref(),
            &mut out.values,
            &mut out.variance,
        );
        let counters = &mut self.metrics.counters;
        counters.clamped += gated.clamped;
        counters.gated_non_finite += gated.non_finite;
        if gated.clamped > 0 && out.sample_flags().contains(SampleFlags::REAL) {
            out.flags |= SampleFlags::DECAYED.bits();
        }
        out.clear_reserved();
        self.last_output = Some(out.values);
        if !out.sample_flags().contains(SampleFlags::LATE) {
            self.last_published = Some((out.sequence, out.source_time_ns));
        }
        sink.publish(out);
        sink.record_output(now_ns, out);
    }

    /// Feeds a forwarded real sample to the predictor. A predictor whose
    /// history fell out of step with the stream (a prediction it could not
    /// make leaves a hole) restarts from this sample rather than refusing
    /// every later one.
    fn observe_real(&mut self, seq: u64, values: &[f64]) {
        let counters = &mut self.metrics.counters;
        match self.predictor.observe(seq, values) {
            Ok(()) => {}
            Err(PredictError::SequenceGap { .. } | PredictError::StaleSequence { .. }) => {
                counters.predictor_errors += 1;
                self.predictor.reset();
                if self.predictor.observe(seq, values).is_err() {
                    counters.predictor_errors += 1;
                }
            }
            Err(_) => counters.predictor_errors += 1,
        }
    }
}
