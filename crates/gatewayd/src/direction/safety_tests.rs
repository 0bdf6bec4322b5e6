//! The output's safety under faults: non-finite predictions, sequences near
//! the top of the range, forward jumps, lost streams, the budget, the ramp
//! out of the hold, the envelope, a reload fed off-thread, and any arrival
//! pattern at all.

use proptest::prelude::*;

use super::tests::{Collect, MS, at_seq, direction, drive, params, real, with_linear};
use super::*;
use tactile_predictor::{LinearExtrapolation, ZeroOrderHold};

/// Stands in for a broken bundle: the inner predictor's output with one
/// value made NaN (no shipped model yields one on demand).
struct Poisoned {
    inner: LinearExtrapolation,
    id: PredictorId,
    mean: bool,
}

impl Predictor for Poisoned {
    fn id(&self) -> PredictorId {
        self.id
    }
    fn channels(&self) -> usize {
        self.inner.channels()
    }
    fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.inner.observe(seq, values)
    }
    fn predict_next(
        &mut self,
        seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        self.inner.predict_next(seq, mean, variance)?;
        if self.mean {
            mean[4] = f64::NAN;
        } else {
            variance[7] = f64::NAN;
        }
        Ok(())
    }
    fn forecast(
        &mut self,
        steps: usize,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        self.inner.forecast(steps, mean, variance)?;
        mean[0] = f64::NAN;
        Ok(())
    }
    fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.inner.correct(seq, values)
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
}

fn poisoned(mean: bool) -> Box<dyn Predictor> {
    Box::new(Poisoned {
        inner: LinearExtrapolation::new(9, 32).unwrap(),
        id: PredictorId::Fc,
        mean,
    })
}

fn all_finite_and_inside(d: &Direction, out: &[Sample]) -> bool {
    let env = &d.params().safety.envelope;
    out.iter().all(|s| {
        s.values()
            .iter()
            .zip(env)
            .all(|(v, e)| v.is_finite() && e.min <= *v && *v <= e.max)
            && s.variances().iter().all(|v| v.is_finite() && *v >= 0.0)
    })
}

#[test]
fn a_chain_member_with_a_non_finite_output_falls_through_and_is_counted() {
    for mean in [true, false] {
        let chain = tactile_predictor::FallbackChain::new(
            vec![poisoned(mean), Box::new(ZeroOrderHold::new(9, 32).unwrap())],
            tactile_predictor::VarianceBound::Scalar(1e9),
        )
        .unwrap();
        let mut d = Direction::new(params(50), Box::new(chain));
        let arrivals = (0..4).map(|k| (k * MS, real(k))).collect();
        let sink = drive(&mut d, arrivals, 4 * MS + MS / 2 + 1);
        let last = sink.out.last().expect("a substitute");
        assert_eq!(last.sequence, 4);
        assert_eq!(last.predictor, PredictorId::Zoh as u8);
        assert_eq!(last.values(), real(3).values());
        assert!(all_finite_and_inside(&d, &sink.out));
        let c = &d.metrics().counters;
        assert_eq!(
            (c.non_finite_mean, c.non_finite_variance),
            (u64::from(mean), u64::from(!mean))
        );
        assert_eq!(c.held, 0);
    }
}

#[test]
fn a_non_finite_prediction_engages_the_hold_instead_of_being_published() {
    let mut d = Direction::new(params(50), poisoned(true));
    let arrivals = (0..4).map(|k| (k * MS, real(k))).collect();
    let sink = drive(&mut d, arrivals, 6 * MS + MS / 2 + 1);
    assert_eq!(sink.out.len(), 7);
    assert!(all_finite_and_inside(&d, &sink.out));
    assert!(
        sink.out[4..]
            .iter()
            .all(|s| s.predictor == PredictorId::Hold as u8)
    );
    assert_eq!(sink.out[4].values[0], real(3).values[0], "position held");
    assert!(sink.events.iter().any(|e| matches!(
        e,
        DirectionEvent::SafetyEngaged {
            reason: SafetyReason::NonFinitePrediction,
            ..
        }
    )));
    // Refused once; the predictor restarts and has no history for 5 and 6.
    assert_eq!(d.metrics().counters.non_finite_mean, 1);
    assert_eq!(d.metrics().counters.predictor_errors, 2);
    assert_eq!(d.metrics().counters.gated_non_finite, 0);
}

#[test]
fn sequences_near_u64_max_are_refused_or_resync_without_overflow() {
    let mut d = direction(50);
    let mut sink = Collect::default();
    for k in 0..4 {
        d.on_sample(k * MS, &real(k), &mut sink);
    }
    for seq in [u64::MAX, u64::MAX - 1, tactile_signal::MAX_SEQUENCE + 1] {
        d.on_sample(4 * MS, &at_seq(seq), &mut sink);
    }
    assert_eq!(
        d.metrics().counters.malformed[usize::from(RejectReason::SequenceOutOfRange.code() - 1)],
        3
    );
    // The highest valid sequence is a resync, and the stream goes on from it.
    let top = tactile_signal::MAX_SEQUENCE;
    d.on_sample(5 * MS, &at_seq(top - 20), &mut sink);
    d.on_sample(6 * MS, &at_seq(top), &mut sink);
    d.poll(40 * MS, &mut sink);
    assert_eq!(d.metrics().counters.sessions, 2);
    // Consecutive from the resync on, through the top and (substituted) past it.
    let after: Vec<u64> = sink.out.iter().map(|s| s.sequence).skip(4).collect();
    let expected: Vec<u64> = (top - 20..top - 20 + after.len() as u64).collect();
    assert_eq!(after, expected);
    assert!(after.len() > 21);
    let at_top = sink.out.iter().find(|s| s.sequence == top).unwrap();
    assert_eq!(at_top.sample_flags(), SampleFlags::REAL);
}

#[test]
fn a_forward_jump_forwards_the_real_sample_waiting_in_the_reorder_buffer() {
    let mut p = params(50);
    p.stream.slack_ns = 5 * MS;
    let mut d = with_linear(p);
    let mut sink = Collect::default();
    d.on_sample(0, &real(0), &mut sink);
    d.on_sample(MS, &real(2), &mut sink); // waits for 1
    d.on_sample(2 * MS, &real(20), &mut sink); // 20 ≥ next (1) + capacity (16)
    let two = sink
        .out
        .iter()
        .find(|s| s.sequence == 2)
        .expect("2 published");
    assert_eq!(two.sample_flags(), SampleFlags::REAL);
    assert_eq!(two.values(), real(2).values());
    assert_eq!(d.metrics().counters.forwarded, 2);
    let seqs: Vec<u64> = sink.out.iter().map(|s| s.sequence).collect();
    assert_eq!(seqs, (0..5).collect::<Vec<_>>());
}

fn safety_params(max_predictions: u32, recover: u32, timeout_ms: u64) -> DirectionParams {
    let mut p = params(max_predictions);
    p.stream.stream_timeout_ns = timeout_ms * MS;
    p.safety.recover_samples = recover;
    p.safety.release_ramp_ns = 4 * MS;
    p
}

#[test]
fn a_lost_stream_ends_with_one_safe_sample_and_a_stream_lost_event() {
    let mut d = with_linear(safety_params(3, 1, 30));
    let mut sink = Collect::default();
    for k in 0..4 {
        d.on_sample(k * MS, &real(k), &mut sink);
    }
    d.poll(100 * MS, &mut sink);
    let last = *sink.out.last().expect("outputs");
    let f = last.sample_flags();
    assert!(f.contains(SampleFlags::HELD | SampleFlags::DECAYED | SampleFlags::PREDICTED));
    assert_eq!(&last.values[3..9], &[0.0; 6], "velocity and force zero");
    let first_held = sink
        .out
        .iter()
        .find(|s| s.predictor == PredictorId::Hold as u8)
        .expect("held");
    assert_eq!(last.values[..3], first_held.values[..3], "position held");
    assert!(matches!(
        sink.events.last(),
        Some(DirectionEvent::StreamLost { last_sequence }) if *last_sequence == last.sequence
    ));
    assert!(!d.is_active());
    // Nothing more until the stream returns, as a new session.
    let n = sink.out.len();
    d.poll(200 * MS, &mut sink);
    assert_eq!(sink.out.len(), n);
    d.on_sample(201 * MS, &real(last.sequence + 1), &mut sink);
    assert_eq!(sink.out.last().unwrap().sequence, last.sequence + 1);
    assert_eq!(d.metrics().counters.sessions, 2);
}

#[test]
fn one_real_sample_does_not_restore_the_prediction_budget() {
    // Budget 3, restored by 5 real samples in a row: three misses, one real
    // sample, one miss is the fourth prediction of the budget.
    let mut d = with_linear(safety_params(3, 5, 1000));
    let mut arrivals: Vec<(u64, Sample)> = (0..4).map(|k| (k * MS, real(k))).collect();
    arrivals.push((7 * MS, real(7)));
    let sink = drive(&mut d, arrivals, 8 * MS + MS / 2 + 1);
    let eight = sink.out.iter().find(|s| s.sequence == 8).expect("8");
    assert_eq!(eight.predictor, PredictorId::Hold as u8);
    assert_eq!(sink.out[7].sample_flags(), SampleFlags::REAL);
    assert!(sink.events.iter().any(|e| matches!(
        e,
        DirectionEvent::SafetyEngaged {
            sequence: 8,
            reason: SafetyReason::TooManyPredictions
        }
    )));
}

#[test]
fn the_output_ramps_out_of_the_hold_instead_of_stepping_back() {
    let mut d = with_linear(safety_params(2, 1, 1000));
    let mut sink = Collect::default();
    for k in 0..3 {
        d.on_sample(k * MS, &real(k), &mut sink);
    }
    d.poll(40 * MS, &mut sink); // held, force ramped to zero
    let held = *sink.out.last().unwrap();
    assert_eq!(held.values[8], 0.0);
    for k in 0..6 {
        let seq = held.sequence + 1 + k;
        d.on_sample(40 * MS + k * MS, &real(seq), &mut sink);
    }
    let back: Vec<&Sample> = sink
        .out
        .iter()
        .filter(|s| s.sequence > held.sequence)
        .collect();
    assert_eq!(back.len(), 6);
    // α = 1/4, 2/4, 3/4, then the stream itself.
    for (j, s) in back.iter().enumerate() {
        let target = real(s.sequence).values[8];
        let alpha = ((j + 1) as f64 / 4.0).min(1.0);
        assert!(
            (s.values[8] - alpha * target).abs() < 1e-12,
            "{j}: {}",
            s.values[8]
        );
        assert_eq!(s.sample_flags().contains(SampleFlags::DECAYED), alpha < 1.0);
        assert!(s.sample_flags().contains(SampleFlags::REAL));
    }
}

#[test]
fn real_samples_outside_the_envelope_are_malformed_and_outputs_are_rate_limited() {
    let mut p = params(50);
    for e in &mut p.safety.envelope {
        *e = Envelope {
            min: -1.0,
            max: 1.0,
            max_step: 0.05,
        };
    }
    let mut d = with_linear(p);
    let mut sink = Collect::default();
    let at = |seq: u64, v: f64| Sample::real(Side::Operator, seq, seq * MS, &[v; 9]).unwrap();
    d.on_sample(0, &at(0, 0.0), &mut sink);
    d.on_sample(MS, &at(1, 0.04), &mut sink);
    d.on_sample(2 * MS, &at(2, 1.5), &mut sink); // beyond the bound
    d.on_sample(3 * MS, &at(3, 0.2), &mut sink); // 2 was missed: no step reference
    d.on_sample(4 * MS, &at(4, 0.4), &mut sink); // a step of 0.2 from 3
    d.poll(4 * MS + 1, &mut sink);
    let c = &d.metrics().counters;
    assert_eq!(
        c.malformed[usize::from(RejectReason::OutsideEnvelope { channel: 0 }.code() - 1)],
        2
    );
    // Whatever was published moved at most one step per sample.
    for w in sink.out.windows(2) {
        for (a, b) in w[0].values().iter().zip(w[1].values()) {
            assert!((a - b).abs() <= 0.05 + 1e-12, "{a} -> {b}");
        }
    }
    let three = sink.out.iter().find(|s| s.sequence == 3).unwrap();
    assert!(
        three
            .sample_flags()
            .contains(SampleFlags::REAL | SampleFlags::DECAYED)
    );
    assert!(c.clamped > 0);
}

/// One step of an adversarial driver: an arrival or a clock tick.
#[derive(Debug, Clone)]
enum Step {
    Arrive {
        seq: u64,
        dt: u64,
        flags: u32,
        value: f64,
    },
    Tick {
        dt: u64,
    },
}

fn step() -> impl Strategy<Value = Step> {
    let seq = prop_oneof![
        0u64..64,
        any::<u64>(),
        (tactile_signal::MAX_SEQUENCE - 64)..=tactile_signal::MAX_SEQUENCE + 64,
    ];
    let value = prop_oneof![
        -20.0f64..20.0,
        Just(f64::NAN),
        Just(f64::INFINITY),
        any::<f64>()
    ];
    prop_oneof![
        (seq, 0u64..3 * MS, 0u32..40, value).prop_map(|(seq, dt, flags, value)| Step::Arrive {
            seq,
            dt,
            flags,
            value
        }),
        (0u64..200 * MS).prop_map(|dt| Step::Tick { dt }),
    ]
}

proptest! {
    /// Any arrivals and clock ticks: within a session each sequence is
    /// published once, in order; every output is finite, inside its
    /// envelope and within one step of the previous output; nothing panics.
    #[test]
    fn no_arrival_pattern_publishes_an_unsafe_or_repeated_sample(
        steps in proptest::collection::vec(step(), 1..200),
        max_step in 0.01f64..5.0,
    ) {
        let mut p = safety_params(5, 3, 50);
        for e in &mut p.safety.envelope {
            e.max_step = max_step;
        }
        let mut d = Direction::new(p, poisoned(true));
        let mut sink = Collect::default();
        let mut t = 0u64;
        for s in steps {
            match s {
                Step::Arrive { seq, dt, flags, value } => {
                    t += dt;
                    let mut sample = at_seq(seq);
                    sample.source_time_ns = t;
                    sample.flags = flags;
                    sample.values[seq as usize % 9] = value;
                    d.poll(t, &mut sink);
                    d.on_sample(t, &sample, &mut sink);
                }
                Step::Tick { dt } => {
                    t += dt;
                    d.poll(t, &mut sink);
                }
            }
        }
        prop_assert!(all_finite_and_inside(&d, &sink.out));
        for w in sink.out.windows(2) {
            for (a, b) in w[0].values().iter().zip(w[1].values()) {
                prop_assert!((a - b).abs() <= max_step * (1.0 + 1e-9) + 1e-12);
            }
        }
        prop_assert_eq!(d.metrics().counters.gated_non_finite, 0);
        // Sessions restart numbering; inside one, strictly consecutive.
        let starts = sink.events.iter().filter(|e| matches!(e, DirectionEvent::SessionStart { .. })).count();
        let breaks = sink.out.windows(2).filter(|w| w[1].sequence != w[0].sequence + 1).count();
        prop_assert!(breaks < starts.max(1));
    }
}

#[test]
fn a_predictor_fed_off_thread_takes_over_with_the_samples_published_meanwhile() {
    let mut d = direction(50);
    let mut sink = Collect::default();
    for k in 0..10 {
        d.on_sample(k * MS, &real(k), &mut sink);
    }
    let replay = d.replay();
    let mut fresh: Box<dyn Predictor> = Box::new(LinearExtrapolation::new(9, 32).unwrap());
    replay.feed(fresh.as_mut());
    // Forwarded while the new predictor was being built.
    for k in 10..12 {
        d.on_sample(k * MS, &real(k), &mut sink);
    }
    let old = d.swap_predictor(fresh, &replay, 12 * MS, &mut sink);
    assert_eq!(old.id(), PredictorId::Linear);
    assert!(matches!(
        sink.events.last(),
        Some(DirectionEvent::PredictorReloaded { .. })
    ));
    d.poll(12 * MS + MS / 2 + 1, &mut sink);
    let twelve = sink.out.last().unwrap();
    assert_eq!(twelve.sequence, 12);
    assert_eq!(twelve.predictor, PredictorId::Linear as u8);
    assert!((twelve.values[0] - real(12).values[0]).abs() < 1e-12);
}

#[test]
fn a_catch_up_round_feeds_what_was_published_since_so_the_swap_feeds_nothing() {
    let mut d = direction(50);
    let mut sink = Collect::default();
    for k in 0..10 {
        d.on_sample(k * MS, &real(k), &mut sink);
    }
    let replay = d.replay();
    let mut fresh: Box<dyn Predictor> = Box::new(LinearExtrapolation::new(9, 32).unwrap());
    replay.feed(fresh.as_mut());
    for k in 10..30 {
        d.on_sample(k * MS, &real(k), &mut sink);
    }
    assert_eq!(d.catch_up(&replay), 20);
    let since = d.replay_since(&replay);
    assert_eq!(since.len(), 20);
    since.feed(fresh.as_mut()); // continues: no reset
    assert_eq!(d.catch_up(&since), 0);
    // Feeding an empty continuation must not reset what the predictor has.
    let nothing = d.replay_since(&since);
    assert!(nothing.is_empty());
    nothing.feed(fresh.as_mut());
    d.swap_predictor(fresh, &nothing, 30 * MS, &mut sink);
    d.poll(30 * MS + MS / 2 + 1, &mut sink);
    let thirty = sink.out.last().unwrap();
    assert_eq!(thirty.sequence, 30);
    assert_eq!(thirty.predictor, PredictorId::Linear as u8);
    assert!(
        (thirty.values[0] - real(30).values[0]).abs() < 1e-12,
        "the line through 10..30 extrapolates exactly: {} vs {}",
        thirty.values[0],
        real(30).values[0]
    );
}
