use proptest::prelude::*;

use super::*;
use tactile_predictor::LinearExtrapolation;

#[derive(Default)]
pub(super) struct Collect {
    pub(super) out: Vec<Sample>,
    pub(super) events: Vec<DirectionEvent>,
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

pub(super) const MS: u64 = 1_000_000;

pub(super) fn params(max_predictions: u32) -> DirectionParams {
    let schema = Schema::paper_default(Side::Operator);
    let n = schema.len();
    DirectionParams {
        stream: StreamParams {
            period_ns: MS,
            slack_ns: MS / 2,
            stream_timeout_ns: 1000 * MS,
            reorder_capacity: 16,
            score_window: 256,
            forward_late: false,
            predict_ahead: true,
            resync_gap: 1000,
            anchor_window: 100,
        },
        safety: SafetyParams {
            max_predictions,
            recover_samples: 1,
            variance_limit: 1e9,
            force_ramp_ns: 10 * MS,
            release_ramp_ns: 1,
            envelope: schema
                .channels
                .iter()
                .map(|c| Envelope {
                    min: -c.limit,
                    max: c.limit,
                    max_step: 2.0 * c.limit,
                })
                .collect(),
        },
        accuracy_range: vec![1.0; n],
        schema,
    }
}

/// Sample `seq` with the values of `real(seq mod 1000)`, at time 0.
pub(super) fn at_seq(seq: u64) -> Sample {
    let mut s = real(seq % 1000);
    s.sequence = seq;
    s.source_time_ns = 0;
    s
}

pub(super) fn real(seq: u64) -> Sample {
    let v: Vec<f64> = (0..9).map(|c| 0.01 * (seq as f64 + c as f64)).collect();
    Sample::real(Side::Operator, seq, seq * MS, &v).expect("sample")
}

pub(super) fn with_linear(params: DirectionParams) -> Direction {
    Direction::new(params, Box::new(LinearExtrapolation::new(9, 32).unwrap()))
}

pub(super) fn direction(max_predictions: u32) -> Direction {
    with_linear(params(max_predictions))
}

/// Feeds arrivals (time, sample) in time order, polling in between.
pub(super) fn drive(d: &mut Direction, mut arrivals: Vec<(u64, Sample)>, end_ns: u64) -> Collect {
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
    assert_eq!(d.metrics().counters.late_scored, 1);
    assert_eq!(d.score().channels()[0].count, 1);
    // Beside it, the hold it replaced (sample 3) is scored: one step of
    // the line off the truth, where the prediction was exact.
    for c in d.score().channels() {
        assert!((c.hold_rmse().expect("scored") - 0.01).abs() < 1e-12);
        assert!(c.rmse_vs_hold().expect("ratio") < 1e-9);
    }
}

#[test]
fn the_shadow_hold_is_the_last_real_sample_even_after_several_substitutes() {
    let mut d = direction(50);
    // 0..4 on time; 4, 5 and 6 arrive late (after their substitutes).
    let mut arrivals: Vec<(u64, Sample)> = (0..4).map(|k| (k * MS, real(k))).collect();
    arrivals.extend([(9 * MS, real(4)), (9 * MS, real(5)), (9 * MS, real(6))]);
    arrivals.extend((7..10).map(|k| (k * MS, real(k))));
    drive(&mut d, arrivals, 10 * MS);
    assert_eq!(d.metrics().counters.late_scored, 3);
    // The holds of 4, 5 and 6 are all sample 3: 1, 2 and 3 steps off.
    let expected = ((1.0 + 4.0 + 9.0) / 3.0f64).sqrt() * 0.01;
    let c = d.score().channels()[2];
    assert!((c.hold_rmse().expect("scored") - expected).abs() < 1e-12);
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
    p.stream.slack_ns = 2 * MS;
    let mut d = with_linear(p);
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
fn a_stream_on_another_schema_is_reported_at_once_and_then_once_a_second() {
    // A one-DOF direction fed the paper's nine channels: every sample is refused.
    let mut p = params(50);
    p.schema = Schema::one_dof(Side::Operator);
    p.safety.envelope.truncate(3);
    p.accuracy_range.truncate(3);
    let mut d = Direction::new(p, Box::new(LinearExtrapolation::new(3, 32).unwrap()));
    let arrivals = (0..2500).map(|k| (k * MS, real(k))).collect();
    let sink = drive(&mut d, arrivals, 2500 * MS);
    let reports: Vec<_> = sink
        .events
        .iter()
        .filter_map(|e| match e {
            DirectionEvent::Rejecting {
                reason,
                rejected,
                received,
            } => Some((*reason, *rejected, *received)),
            _ => None,
        })
        .collect();
    let reason = RejectReason::WrongChannelCount {
        found: 9,
        expected: 3,
    };
    // The first at the first sample, then one per second with the counts
    // since the previous report.
    assert_eq!(
        reports,
        [(reason, 1, 1), (reason, 1000, 1000), (reason, 1000, 1000)]
    );
    assert_eq!(d.metrics().counters.malformed_total(), 2500);
    assert!(sink.out.is_empty());
}

#[test]
fn duplicates_and_malformed_samples_are_dropped_and_counted() {
    let mut d = direction(50);
    let mut bad = real(2);
    bad.values[3] = f64::NAN;
    let arrivals = vec![(0, real(0)), (10, real(0)), (MS, real(1)), (2 * MS, bad)];
    let sink = drive(&mut d, arrivals, 2 * MS + MS / 2);
    assert_eq!(d.metrics().counters.duplicates, 1);
    assert_eq!(d.metrics().counters.malformed_total(), 1);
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
        let m = &d.metrics().counters;
        prop_assert_eq!(m.forwarded + m.substituted, sink.out.len() as u64);
        prop_assert!(m.late_scored <= m.substituted);
    }
}

/// Sample `seq` with `real(seq mod 500)`'s values, produced at `source_ms`.
fn produced(seq: u64, source_ms: u64) -> Sample {
    let mut s = real(seq % 500);
    s.sequence = seq;
    s.source_time_ns = source_ms * MS;
    s
}

#[test]
fn a_stalled_stream_catching_up_after_it_was_lost_republishes_nothing() {
    let mut d = direction(50);
    let mut sink = Collect::default();
    for k in 0..10 {
        d.on_sample(k * MS, &produced(k, k), &mut sink);
        d.poll(k * MS, &mut sink);
    }
    // The sender stalls past the stream timeout: substitutes, then the final
    // safe sample, are published for the sequence numbers it owes.
    d.poll(1300 * MS, &mut sink);
    assert!(!d.is_active());
    let published = sink.out.len();
    let last = sink.out.last().expect("outputs").sequence;
    // Then its backlog arrives, produced when it should have been.
    for k in 10..=last {
        d.on_sample(1300 * MS + k, &produced(k, k), &mut sink);
    }
    assert_eq!(
        sink.out.len(),
        published,
        "a sequence number published twice"
    );
    assert!(!d.is_active());
    // Samples past the lost ones start the next session, in order.
    for k in last + 1..last + 20 {
        d.on_sample(1301 * MS + k, &produced(k, k), &mut sink);
        d.poll(1301 * MS + k, &mut sink);
    }
    let seqs: Vec<u64> = sink.out.iter().map(|s| s.sequence).collect();
    assert!(seqs.windows(2).all(|w| w[1] > w[0]), "{seqs:?}");
    assert_eq!(*seqs.last().expect("outputs"), last + 19);
    // A restarted sender numbering from 0 again, later in time, is a new session.
    d.on_sample(5000 * MS, &produced(0, 5000), &mut sink);
    assert_eq!(sink.out.last().expect("outputs").sequence, 0);
}
