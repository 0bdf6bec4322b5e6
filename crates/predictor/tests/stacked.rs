//! `select = "stacked"`: the chain's fitted combination of its members.

use proptest::prelude::*;
use tactile_predictor::{
    BuildError, FallbackChain, LinearExtrapolation, Predictor, STACK_WARM_UP, Selection,
    VarianceBound, ZeroOrderHold,
};

const HALF_LIFE: f64 = 200.0;

fn members() -> Vec<Box<dyn Predictor>> {
    vec![
        Box::new(LinearExtrapolation::new(1, 8).unwrap()),
        Box::new(ZeroOrderHold::new(1, 8).unwrap()),
    ]
}

fn stacked() -> FallbackChain {
    FallbackChain::new(members(), VarianceBound::Scalar(f64::MAX))
        .and_then(|c| c.with_selection(Selection::Stacked, HALF_LIFE))
        .unwrap()
}

/// A noisy sine sampled 40 times a period, every fifth and sixth sample lost and
/// its truth arriving three samples late. Per predictor the squared errors
/// of the substitutes after `skip` of them, and the chain's variances.
fn replay(p: &mut dyn Predictor, skip: usize) -> (f64, Vec<f64>) {
    let noise = |k: u64| ((k as f64 * 12.9898).sin() * 43758.5453).fract() - 0.5;
    let x = |k: u64| (k as f64 * std::f64::consts::TAU / 40.0).sin() + 0.1 * noise(k);
    let (mut m, mut v) = ([0.0], [0.0]);
    let (mut late, mut sq, mut n, mut variances) = (Vec::new(), 0.0, 0, Vec::new());
    for k in 0..4000_u64 {
        late.retain(|&s: &u64| {
            let due = s + 3 <= k;
            if due {
                p.correct(s, &[x(s)]).unwrap();
            }
            !due
        });
        if k % 6 >= 4 && k > 10 {
            p.predict_next(k, &mut m, &mut v).unwrap();
            assert!(m[0].is_finite() && v[0].is_finite() && v[0] >= 0.0);
            n += 1;
            if n > skip {
                sq += (m[0] - x(k)).powi(2);
                variances.push(v[0]);
            }
            late.push(k);
        } else {
            p.observe(k, &[x(k)]).unwrap();
        }
    }
    (sq, variances)
}

/// On a sine, the line through the last samples overshoots at the peaks and
/// the hold lags: neither is right, a fixed blend of the two is better than
/// both, and the stack finds it from the late truths.
#[test]
fn the_stack_beats_each_of_its_members_where_a_blend_of_them_is_better() {
    let skip = 200;
    let (chain, variances) = replay(&mut stacked(), skip);
    let mut alone = members();
    let line = replay(alone[0].as_mut(), skip).0;
    let hold = replay(alone[1].as_mut(), skip).0;
    assert!(
        chain < 0.9 * line.min(hold),
        "stacked {chain:.4}, linear {line:.4}, hold {hold:.4}"
    );
    assert!(variances.iter().all(|v| v.is_finite()));
}

/// Before `STACK_WARM_UP` scored substitutes the chain publishes as
/// `lowest-error` would; a chain of one member has nothing to combine.
#[test]
fn before_the_warm_up_the_stack_publishes_as_lowest_error_and_one_member_is_refused() {
    let lowest = FallbackChain::new(members(), VarianceBound::Scalar(f64::MAX))
        .and_then(|c| c.with_selection(Selection::LowestError, HALF_LIFE))
        .unwrap();
    let (mut a, mut b) = (stacked(), lowest);
    let (mut ma, mut va, mut mb, mut vb) = ([0.0], [0.0], [0.0], [0.0]);
    for k in 0..4 {
        a.observe(k, &[k as f64 * 0.5]).unwrap();
        b.observe(k, &[k as f64 * 0.5]).unwrap();
    }
    for k in 4..(4 + STACK_WARM_UP - 1) {
        a.predict_next(k, &mut ma, &mut va).unwrap();
        b.predict_next(k, &mut mb, &mut vb).unwrap();
        assert_eq!((ma, va), (mb, vb), "sample {k}");
        a.correct(k, &[1.0]).unwrap();
        b.correct(k, &[1.0]).unwrap();
    }
    let one: Vec<Box<dyn Predictor>> = vec![Box::new(ZeroOrderHold::new(1, 8).unwrap())];
    let err = FallbackChain::new(one, VarianceBound::Scalar(1.0))
        .and_then(|c| c.with_selection(Selection::Stacked, HALF_LIFE))
        .unwrap_err();
    assert!(matches!(err, BuildError::Config { ref field, .. } if field == "select"));
}

/// Members whose outputs overflow the spreads never reach the gains: the
/// chain keeps publishing finite values.
#[test]
fn a_member_far_off_scale_leaves_the_published_values_finite() {
    let mut c = stacked();
    let (mut m, mut v) = ([0.0], [0.0]);
    c.observe(0, &[0.0]).unwrap();
    c.observe(1, &[1e300]).unwrap();
    for k in 2..100 {
        c.predict_next(k, &mut m, &mut v).unwrap();
        assert!(m[0].is_finite(), "sample {k}: {m:?}");
        c.correct(k, &[f64::MAX]).unwrap();
    }
}

#[derive(Debug, Clone)]
enum Call {
    Observe(f64),
    Predict,
    Correct { back: usize, value: f64 },
}

/// Ordinary values and the worst finite ones a peer can send.
fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0f64..10.0,
        1 => prop_oneof![Just(f64::MAX), Just(-f64::MAX), Just(1e300), Just(-1e300), Just(0.0)],
    ]
}

fn call() -> impl Strategy<Value = Call> {
    prop_oneof![
        2 => value().prop_map(Call::Observe),
        3 => Just(Call::Predict),
        3 => (0usize..6, value()).prop_map(|(back, value)| Call::Correct { back, value }),
    ]
}

proptest! {
    /// Whatever finite values arrive and in whatever order the truths come
    /// back, once a sample has arrived every prediction is published, with
    /// a finite mean and a non-negative variance.
    #[test]
    fn every_published_value_is_finite_whatever_the_stream(
        first in value(), calls in proptest::collection::vec(call(), 1..300),
    ) {
        let mut c = stacked();
        c.observe(0, &[first]).unwrap();
        let (mut seq, mut pending) = (1_u64, Vec::new());
        let (mut m, mut v) = ([0.0], [0.0]);
        for call in calls {
            match call {
                Call::Observe(x) => {
                    c.observe(seq, &[x]).unwrap();
                    seq += 1;
                }
                Call::Predict => {
                    c.predict_next(seq, &mut m, &mut v).unwrap();
                    prop_assert!(m[0].is_finite(), "mean {m:?} at {seq}");
                    // Infinite is how a member says "unknown" (the gateway publishes
                    // its largest finite value); NaN or negative never.
                    prop_assert!(v[0] >= 0.0, "variance {v:?} at {seq}");
                    pending.push(seq);
                    seq += 1;
                }
                Call::Correct { back, value } => {
                    if pending.is_empty() {
                        continue;
                    }
                    let late = pending.remove(pending.len() - 1 - back.min(pending.len() - 1));
                    c.correct(late, &[value]).unwrap();
                }
            }
        }
    }
}

/// The rule as `stack`'s docs state it, recomputed beside the chain from
/// its members standing alone: scores (first error sets, then the EWMA),
/// the weighted normal equations about the last member, the ridge toward
/// the lowest-error member, the 2 × 2 solve by Cramer's rule.
#[test]
fn the_published_mean_and_variance_are_the_documented_fit_of_the_members_alone() {
    use tactile_predictor::{STACK_HALF_LIFE, STACK_RIDGE};
    let parts = || -> Vec<Box<dyn Predictor>> {
        vec![
            Box::new(LinearExtrapolation::new(1, 8).unwrap()),
            Box::new(LinearExtrapolation::new(1, 3).unwrap()),
            Box::new(ZeroOrderHold::new(1, 8).unwrap()),
        ]
    };
    let mut c = FallbackChain::new(parts(), VarianceBound::Scalar(f64::MAX))
        .and_then(|c| c.with_selection(Selection::Stacked, HALF_LIFE))
        .unwrap();
    let mut alone = parts();
    let alpha = 1.0 - 0.5_f64.powf(1.0 / HALF_LIFE);
    let beta = 1.0 - 0.5_f64.powf(1.0 / STACK_HALF_LIFE);
    let (mut error, mut a, mut b) = ([f64::NAN; 3], [[0.0; 2]; 2], [0.0; 2]);
    let (mut gain, mut updates) = (None::<[f64; 2]>, 0_u64);
    let best = |error: &[f64; 3]| {
        let rank = |i: usize| {
            if error[i].is_nan() {
                f64::INFINITY
            } else {
                error[i]
            }
        };
        (0..3).fold(0, |b, i| if rank(i) < rank(b) { i } else { b })
    };
    let noise = |k: u64| ((k as f64 * 12.9898).sin() * 43758.5453).fract() - 0.5;
    let x = |k: u64| (k as f64 * std::f64::consts::TAU / 40.0).sin() + 0.1 * noise(k);
    let mut pending: std::collections::VecDeque<(u64, [f64; 3])> = Default::default();
    let (mut m, mut v) = ([0.0], [0.0]);
    let mut checked = 0;
    for k in 0..3000_u64 {
        while pending.front().is_some_and(|&(s, _)| s + 3 <= k) {
            let (s, means) = pending.pop_front().unwrap();
            let truth = x(s);
            c.correct(s, &[truth]).unwrap();
            alone
                .iter_mut()
                .for_each(|p| p.correct(s, &[truth]).unwrap());
            for i in 0..3 {
                let e = (means[i] - truth).powi(2);
                error[i] = if error[i].is_nan() {
                    e
                } else {
                    error[i] + alpha * (e - error[i])
                };
            }
            let h = means[2];
            let (xs, t) = ([means[0] - h, means[1] - h], truth - h);
            for i in 0..2 {
                for j in 0..2 {
                    a[i][j] += beta * (xs[i] * xs[j] - a[i][j]);
                }
                b[i] += beta * (xs[i] * t - b[i]);
            }
            updates += 1;
            if updates >= STACK_WARM_UP {
                let r = STACK_RIDGE * (a[0][0] + a[1][1]) / 2.0;
                let prior = |i: usize| f64::from(best(&error) == i);
                let (m00, m01, m10, m11) = (a[0][0] + r, a[0][1], a[1][0], a[1][1] + r);
                let (r0, r1) = (b[0] + r * prior(0), b[1] + r * prior(1));
                let det = m00 * m11 - m01 * m10;
                gain = Some([(r0 * m11 - m01 * r1) / det, (m00 * r1 - r0 * m10) / det]);
            }
        }
        if k % 6 >= 4 && k > 10 {
            c.predict_next(k, &mut m, &mut v).unwrap();
            let mut means = [0.0; 3];
            let mut vars = [0.0; 3];
            for (i, p) in alone.iter_mut().enumerate() {
                let (mut pm, mut pv) = ([0.0], [0.0]);
                p.predict_next(k, &mut pm, &mut pv).unwrap();
                (means[i], vars[i]) = (pm[0], pv[0]);
            }
            if let Some(g) = gain {
                let h = means[2];
                let mu = h + g[0] * (means[0] - h) + g[1] * (means[1] - h);
                let var = vars[best(&error)] + (mu - means[best(&error)]).powi(2);
                assert!(
                    (m[0] - mu).abs() <= 1e-9 * (1.0 + mu.abs()),
                    "{k}: {} vs {mu}",
                    m[0]
                );
                assert!(
                    (v[0] - var).abs() <= 1e-9 * (1.0 + var.abs()),
                    "{k}: {} vs {var}",
                    v[0]
                );
                checked += 1;
            }
            pending.push_back((k, means));
        } else {
            c.observe(k, &[x(k)]).unwrap();
            alone
                .iter_mut()
                .for_each(|p| p.observe(k, &[x(k)]).unwrap());
        }
    }
    assert!(
        checked > 900,
        "{checked} predictions checked against the reference"
    );
}
