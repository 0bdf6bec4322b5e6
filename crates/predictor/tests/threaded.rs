//! The predictor thread: caught up, it is the predictor it wraps, bit for
//! bit; behind, a hold stands in and the thread still ends up where it
//! would be on one thread; stuck, the caller never waits and a reset
//! brings it back.

mod support;

use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use proptest::prelude::*;
use tactile_predictor::{
    Engine, InferenceFault, LinearExtrapolation, OnnxPredictor, PredictError, Predictor,
    QUEUE_CAPACITY, ThreadedPredictor,
};
use tactile_signal::{MAX_SEQUENCE, PredictorId, Schema, Side};

const CAUGHT_UP: Duration = Duration::from_secs(10);

/// One call on a predictor, as a test script makes it.
#[derive(Debug, Clone)]
enum Step {
    Observe(Vec<f64>),
    Predict,
    /// The late truth of the prediction made this many predictions ago
    /// (among those not corrected yet).
    Correct(usize, Vec<f64>),
    Reset,
}

/// What a call returned: the prediction (bits) and its id, or an error.
/// Which error may differ: after a failed prediction the wrapped predictor
/// refuses the next call as out of sequence, the threaded one as lacking
/// history; either restarts at the next real sample.
type Outcome = Result<Option<(Vec<u64>, Vec<u64>, PredictorId)>, ()>;

/// Runs `steps` on `p`; `settle` after every call (the threaded predictor
/// waits for its thread there).
fn run<P: Predictor>(p: &mut P, steps: &[Step], mut settle: impl FnMut(&mut P)) -> Vec<Outcome> {
    let n = p.channels();
    let mut seq = 0u64;
    let mut predicted: Vec<u64> = Vec::new();
    let mut out = Vec::new();
    for step in steps {
        let outcome = match step {
            Step::Observe(values) => {
                // As the gateway does: a history with a hole (a prediction
                // that failed) restarts at the next real sample.
                let r = p.observe(seq, &values[..n]).or_else(|_| {
                    p.reset();
                    predicted.clear();
                    p.observe(seq, &values[..n])
                });
                seq += 1;
                r.map(|()| None)
            }
            Step::Predict => {
                let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
                let r = p.predict_next(seq, &mut m, &mut v);
                if r.is_ok() {
                    predicted.push(seq);
                }
                seq += 1;
                r.map(|()| {
                    let bits = |x: &[f64]| x.iter().map(|f| f.to_bits()).collect();
                    Some((bits(&m), bits(&v), p.id()))
                })
            }
            // Each prediction is corrected once at most.
            Step::Correct(back, values) => match predicted.len().checked_sub(back + 1) {
                Some(i) => p.correct(predicted.remove(i), &values[..n]).map(|()| None),
                None => Ok(None),
            },
            Step::Reset => {
                p.reset();
                predicted.clear();
                Ok(None)
            }
        };
        settle(p);
        out.push(outcome.map_err(|_| ()));
    }
    out
}

fn settled(p: &mut ThreadedPredictor) {
    assert!(
        p.wait_caught_up(CAUGHT_UP),
        "the predictor thread never caught up"
    );
}

fn step(channels: usize) -> impl Strategy<Value = Step> {
    let values = || proptest::collection::vec(-10.0..10.0f64, channels);
    prop_oneof![
        4 => values().prop_map(Step::Observe),
        3 => Just(Step::Predict),
        1 => (0..4usize, values()).prop_map(|(b, v)| Step::Correct(b, v)),
        1 => Just(Step::Reset),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Caught up after every call, the threaded predictor returns what the
    /// predictor it wraps returns on the caller's thread, bit for bit,
    /// errors included.
    #[test]
    fn caught_up_it_is_the_predictor_it_wraps(steps in proptest::collection::vec(step(3), 1..60)) {
        let make = || LinearExtrapolation::new(3, 8).unwrap();
        let mut direct = make();
        let want = run(&mut direct, &steps, |_| {});
        let mut threaded = ThreadedPredictor::spawn(Box::new(make()), "predict-test").unwrap();
        let got = run(&mut threaded, &steps, settled);
        prop_assert_eq!(got, want);
        prop_assert_eq!(threaded.late_predictions(), 0);
    }
}

/// A stream of the shipped operator ResNet with misses and late truths,
/// through the thread and directly: the same predictions, bit for bit.
#[test]
fn the_shipped_resnet_on_its_thread_predicts_as_on_the_callers() {
    let Some(dir) = support::bundle_dir(Side::Operator, "resnet") else {
        return;
    };
    let schema = Schema::paper_default(Side::Operator);
    let make = || OnnxPredictor::load(&dir, &schema).unwrap();
    assert_eq!(make().engine(), Engine::StaticPlan);
    let sim = tactile_sim::simulate(
        tactile_sim::Task::TappingMaxStiffnessZ,
        &tactile_sim::SimConfig::default(),
        1.2,
        0,
    )
    .unwrap();
    let mut steps = Vec::new();
    for k in 0..1000usize {
        let row = sim.operator_row(k).to_vec();
        // Misses once the network's window is full.
        if k >= 200 && (k % 7 == 3 || k % 7 == 4) {
            steps.push(Step::Predict);
            if k % 14 == 4 {
                steps.push(Step::Correct(1, row));
            }
        } else {
            steps.push(Step::Observe(row));
        }
    }
    let want = run(&mut make(), &steps, |_| {});
    let mut threaded = ThreadedPredictor::spawn(Box::new(make()), "predict-test").unwrap();
    let got = run(&mut threaded, &steps, settled);
    let predictions = want.iter().filter(|o| matches!(o, Ok(Some(_)))).count();
    assert!(predictions > 200, "{predictions} predictions");
    assert_eq!(got, want);
    assert_eq!(threaded.late_predictions(), 0);
}

/// A predictor whose calls can be slowed, blocked or made to fail.
struct Probe {
    inner: LinearExtrapolation,
    delay: Duration,
    /// While `false`, `observe` blocks (the thread is stuck).
    open: Arc<(Mutex<bool>, Condvar)>,
    fail: bool,
    /// Predictions come out NaN.
    nan: bool,
}

impl Probe {
    fn new() -> Probe {
        Probe {
            inner: LinearExtrapolation::new(3, 8).unwrap(),
            delay: Duration::ZERO,
            open: Arc::new((Mutex::new(true), Condvar::new())),
            fail: false,
            nan: false,
        }
    }

    fn poison(&self, mean: &mut [f64]) {
        if self.nan {
            mean.fill(f64::NAN);
        }
    }

    fn check(&self) -> Result<(), PredictError> {
        std::thread::sleep(self.delay);
        if self.fail {
            return Err(PredictError::Inference {
                engine: Engine::StaticPlan,
                fault: InferenceFault::Run,
            });
        }
        Ok(())
    }
}

fn set_open(open: &(Mutex<bool>, Condvar), value: bool) {
    *open.0.lock().unwrap() = value;
    open.1.notify_all();
}

impl Predictor for Probe {
    fn id(&self) -> PredictorId {
        self.inner.id()
    }
    fn channels(&self) -> usize {
        3
    }
    fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        let (lock, wake) = &*self.open;
        let _open = wake
            .wait_while(lock.lock().unwrap(), |open| !*open)
            .unwrap();
        self.inner.observe(seq, values)
    }
    fn predict_next(&mut self, seq: u64, m: &mut [f64], v: &mut [f64]) -> Result<(), PredictError> {
        self.check()?;
        self.inner.predict_next(seq, m, v)?;
        self.poison(m);
        Ok(())
    }
    fn forecast(&mut self, steps: usize, m: &mut [f64], v: &mut [f64]) -> Result<(), PredictError> {
        self.check()?;
        self.inner.forecast(steps, m, v)?;
        self.poison(m);
        Ok(())
    }
    fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.inner.correct(seq, values)
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
}

fn ramp(p: &mut dyn Predictor, seqs: std::ops::Range<u64>) {
    for s in seqs {
        let t = s as f64;
        p.observe(s, &[t, 2.0 * t, 1.0]).unwrap();
    }
}

/// The thread still computing at the deadline: the hold answers at once,
/// flagged as the hold, counted; the thread then makes its own prediction
/// of that sample, so the next one is what one thread would have given.
#[test]
fn behind_at_the_deadline_the_hold_answers_and_the_thread_keeps_its_own_prediction() {
    let mut slow = Probe::new();
    slow.delay = Duration::from_millis(200);
    let mut threaded = ThreadedPredictor::spawn(Box::new(slow), "predict-test").unwrap();
    let mut direct = LinearExtrapolation::new(3, 8).unwrap();
    ramp(&mut threaded, 0..10);
    ramp(&mut direct, 0..10);
    let (mut m, mut v) = ([0.0; 3], [0.0; 3]);
    threaded.predict_next(10, &mut m, &mut v).unwrap();
    assert_eq!(m, [9.0, 18.0, 1.0], "the hold repeats the last sample");
    assert_eq!(threaded.id(), PredictorId::Zoh);
    assert_eq!(threaded.late_predictions(), 1);

    assert!(threaded.wait_caught_up(CAUGHT_UP));
    let (mut dm, mut dv) = ([0.0; 3], [0.0; 3]);
    direct.predict_next(10, &mut dm, &mut dv).unwrap();
    direct.predict_next(11, &mut dm, &mut dv).unwrap();
    threaded.predict_next(11, &mut m, &mut v).unwrap();
    assert_eq!(
        (m, v),
        (dm, dv),
        "sample 11 from a history holding its own 10"
    );
    assert_eq!(threaded.id(), PredictorId::Linear);
    assert_eq!(threaded.late_predictions(), 1);
}

/// A stuck thread: the queue fills, the calls that do not fit are dropped
/// and counted, every prediction comes from the hold without waiting; once
/// the thread moves again a reset brings it back.
#[test]
fn a_stuck_thread_never_blocks_the_caller_and_a_reset_brings_it_back() {
    let probe = Probe::new();
    let open = Arc::clone(&probe.open);
    let mut threaded = ThreadedPredictor::spawn(Box::new(probe), "predict-test").unwrap();
    set_open(&open, false);
    let total = QUEUE_CAPACITY as u64 + 100;
    ramp(&mut threaded, 0..total);
    assert!(threaded.dropped_calls() >= 99, "{:?}", threaded);
    let (mut m, mut v) = ([0.0; 3], [0.0; 3]);
    for seq in total..total + 3 {
        threaded.predict_next(seq, &mut m, &mut v).unwrap();
        assert_eq!(threaded.id(), PredictorId::Zoh);
    }
    assert_eq!(m[0], (total - 1) as f64);
    assert_eq!(threaded.late_predictions(), 3);

    set_open(&open, true);
    assert!(threaded.wait_caught_up(CAUGHT_UP));
    // The next call gets a restart through first: the thread has no history
    // then, the caller's hold has, and answers.
    threaded.correct(total + 1, &[0.0; 3]).unwrap();
    assert!(threaded.wait_caught_up(CAUGHT_UP));
    threaded.predict_next(total + 3, &mut m, &mut v).unwrap();
    assert_eq!(
        (threaded.id(), m[0]),
        (PredictorId::Zoh, (total - 1) as f64)
    );
    assert_eq!(threaded.late_predictions(), 4);
    threaded.reset();
    ramp(&mut threaded, 0..10);
    assert!(threaded.wait_caught_up(CAUGHT_UP));
    threaded.predict_next(10, &mut m, &mut v).unwrap();
    assert_eq!(threaded.id(), PredictorId::Linear);
    assert_eq!(m, [10.0, 20.0, 1.0]);
    assert_eq!(threaded.late_predictions(), 4);
}

/// The wrapped predictor's error is the threaded one's, as on one thread.
#[test]
fn the_wrapped_predictors_error_is_returned() {
    let mut failing = Probe::new();
    failing.fail = true;
    let mut threaded = ThreadedPredictor::spawn(Box::new(failing), "predict-test").unwrap();
    ramp(&mut threaded, 0..5);
    assert!(threaded.wait_caught_up(CAUGHT_UP));
    let (mut m, mut v) = ([0.0; 3], [0.0; 3]);
    let err = threaded.predict_next(5, &mut m, &mut v).unwrap_err();
    assert!(matches!(err, PredictError::Inference { .. }), "{err:?}");
    assert_eq!(threaded.late_predictions(), 0);
    // A call the caller's checks refuse never reaches the thread.
    let refused = threaded.observe(0, &[f64::NAN, 0.0, 0.0]).unwrap_err();
    assert!(
        matches!(refused, PredictError::NonFinite { .. }),
        "{refused:?}"
    );
    assert!(threaded.wait_caught_up(CAUGHT_UP));
}

/// A network that outputs NaN: the threaded predictor hands the NaN on as
/// the wrapped one would, so the caller's own check refuses it; the hold
/// never passes for the network.
#[test]
fn a_nan_from_the_wrapped_predictor_reaches_the_callers_check() {
    let mut nan = Probe::new();
    nan.nan = true;
    let mut threaded = ThreadedPredictor::spawn(Box::new(nan), "predict-test").unwrap();
    ramp(&mut threaded, 0..5);
    assert!(threaded.wait_caught_up(CAUGHT_UP));
    let (mut m, mut v) = ([0.0; 3], [0.0; 3]);
    threaded.predict_next(5, &mut m, &mut v).unwrap();
    assert!(m.iter().all(|x| x.is_nan()), "{m:?}");
    assert_eq!(threaded.id(), PredictorId::Linear);
    assert!(matches!(
        tactile_predictor::check_prediction(&m, &v),
        Err(PredictError::NonFiniteOutput { output: "mean", .. })
    ));
}

/// Sequence numbers at and past the largest a sample carries: refused by
/// the wrapped predictor and by the threaded one alike, before anything is
/// queued; nothing is predicted after the largest.
#[test]
fn sequence_numbers_past_the_largest_are_refused_alike() {
    let mut direct = LinearExtrapolation::new(3, 8).unwrap();
    let mut threaded = ThreadedPredictor::spawn(
        Box::new(LinearExtrapolation::new(3, 8).unwrap()),
        "predict-test",
    )
    .unwrap();
    let (mut m, mut v) = ([0.0; 3], [0.0; 3]);
    for p in [&mut direct as &mut dyn Predictor, &mut threaded] {
        for seq in [MAX_SEQUENCE + 1, u64::MAX] {
            let refused = p.observe(seq, &[1.0, 2.0, 3.0]).unwrap_err();
            assert!(
                matches!(refused, PredictError::SequenceTooLarge { .. }),
                "{refused:?}"
            );
        }
        p.observe(MAX_SEQUENCE - 1, &[1.0, 2.0, 3.0]).unwrap();
        p.observe(MAX_SEQUENCE, &[1.0, 2.0, 3.0]).unwrap();
        let refused = p
            .predict_next(MAX_SEQUENCE + 1, &mut m, &mut v)
            .unwrap_err();
        assert!(
            matches!(refused, PredictError::SequenceTooLarge { .. }),
            "{refused:?}"
        );
    }
    assert!(threaded.wait_caught_up(CAUGHT_UP));
    assert_eq!(
        (threaded.late_predictions(), threaded.dropped_calls()),
        (0, 0)
    );
}
