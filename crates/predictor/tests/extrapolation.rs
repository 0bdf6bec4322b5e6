//! Zero-order hold and linear extrapolation against closed forms.

use proptest::prelude::*;
use tactile_predictor::{BuildError, LinearExtrapolation, PredictError, Predictor, ZeroOrderHold};

fn feed(p: &mut dyn Predictor, rows: &[Vec<f64>]) {
    for (seq, row) in rows.iter().enumerate() {
        p.observe(seq as u64, row).unwrap();
    }
}

#[test]
fn hold_repeats_the_newest_sample_with_variance_growing_linearly() {
    let mut p = ZeroOrderHold::new(2, 8).unwrap();
    // First differences (1, -2) then (3, 0): mean squares 5.0 and 2.0.
    feed(&mut p, &[vec![0.0, 5.0], vec![1.0, 3.0], vec![4.0, 3.0]]);
    let (mut m, mut v) = ([0.0; 2], [0.0; 2]);
    for k in 1..=3 {
        p.predict_next(2 + k, &mut m, &mut v).unwrap();
        assert_eq!(m, [4.0, 3.0]);
        assert_eq!(v, [5.0 * k as f64, 2.0 * k as f64]);
    }
}

#[test]
fn hold_variance_is_infinite_until_a_residual_exists() {
    let mut p = ZeroOrderHold::new(1, 8).unwrap();
    p.observe(7, &[2.0]).unwrap();
    let (mut m, mut v) = ([0.0], [0.0]);
    p.predict_next(8, &mut m, &mut v).unwrap();
    assert_eq!((m[0], v[0]), (2.0, f64::INFINITY));
}

#[test]
fn linear_extrapolation_variance_is_the_integrated_random_walk() {
    let mut p = LinearExtrapolation::new(1, 16).unwrap();
    // Second differences: 1 and -1, mean square 1.
    feed(&mut p, &[vec![0.0], vec![0.0], vec![1.0], vec![1.0]]);
    let (mut m, mut v) = ([0.0; 4], [0.0; 4]);
    p.forecast(4, &mut m, &mut v).unwrap();
    assert_eq!(m, [1.0; 4]);
    assert_eq!(v, [1.0, 5.0, 14.0, 30.0]);
}

#[test]
fn a_late_correction_changes_the_next_predictions() {
    let mut p = LinearExtrapolation::new(1, 8).unwrap();
    feed(&mut p, &[vec![0.0], vec![1.0], vec![2.0]]);
    let (mut m, mut v) = ([0.0], [0.0]);
    p.predict_next(3, &mut m, &mut v).unwrap();
    assert_eq!(m[0], 3.0);
    // The true sample 3 was 5: the line now goes through (2, 2) and (3, 5).
    p.correct(3, &[5.0]).unwrap();
    p.predict_next(4, &mut m, &mut v).unwrap();
    assert_eq!(m[0], 8.0);
}

#[test]
fn bad_calls_are_refused_with_what_is_wrong() {
    let mut p = ZeroOrderHold::new(2, 4).unwrap();
    let (mut m, mut v) = ([0.0; 2], [0.0; 2]);
    assert!(matches!(
        p.predict_next(0, &mut m, &mut v),
        Err(PredictError::NotEnoughHistory {
            needed: 1,
            have: 0,
            ..
        })
    ));
    p.observe(10, &[1.0, 2.0]).unwrap();
    assert!(matches!(
        p.observe(12, &[1.0, 2.0]),
        Err(PredictError::SequenceGap {
            expected: 11,
            found: 12
        })
    ));
    assert!(matches!(
        p.observe(10, &[1.0, 2.0]),
        Err(PredictError::StaleSequence {
            expected: 11,
            found: 10
        })
    ));
    assert!(matches!(
        p.observe(11, &[1.0]),
        Err(PredictError::ChannelCount {
            expected: 2,
            found: 1
        })
    ));
    assert!(matches!(
        p.observe(11, &[1.0, f64::NAN]),
        Err(PredictError::NonFinite {
            seq: 11,
            channel: 1,
            ..
        })
    ));
    assert!(matches!(
        p.predict_next(11, &mut [0.0], &mut v),
        Err(PredictError::BufferTooSmall {
            buffer: "mean",
            needed: 2,
            found: 1
        })
    ));
    assert!(matches!(
        p.correct(10, &[1.0, 2.0]),
        Err(PredictError::NotProvisional { seq: 10 })
    ));
    assert!(matches!(
        p.correct(11, &[1.0, 2.0]),
        Err(PredictError::CorrectionAhead { seq: 11, next: 11 })
    ));
    // None of the refused calls changed the history.
    p.predict_next(11, &mut m, &mut v).unwrap();
    assert_eq!(m, [1.0, 2.0]);
    assert!(matches!(
        ZeroOrderHold::new(2, 0),
        Err(BuildError::Config { field, .. }) if field == "residual-window"
    ));
}

#[test]
fn reset_accepts_any_sequence_number() {
    let mut p = LinearExtrapolation::new(1, 4).unwrap();
    feed(&mut p, &[vec![0.0], vec![1.0]]);
    p.reset();
    p.observe(1000, &[3.0]).unwrap();
    let (mut m, mut v) = ([0.0], [0.0]);
    assert!(matches!(
        p.predict_next(1001, &mut m, &mut v),
        Err(PredictError::NotEnoughHistory {
            needed: 2,
            have: 1,
            ..
        })
    ));
}

proptest! {
    #[test]
    fn linear_extrapolation_is_exact_on_lines(
        a in -100.0f64..100.0, b in -10.0f64..10.0, start in 0u64..1000, steps in 1usize..20,
    ) {
        let mut p = LinearExtrapolation::new(1, 8).unwrap();
        for i in 0..5u64 {
            p.observe(start + i, &[a + b * i as f64]).unwrap();
        }
        let (mut fm, mut fv) = (vec![0.0; steps], vec![0.0; steps]);
        p.forecast(steps, &mut fm, &mut fv).unwrap();
        for k in 0..steps {
            let (mut m, mut v) = ([0.0], [0.0]);
            p.predict_next(start + 5 + k as u64, &mut m, &mut v).unwrap();
            let exact = a + b * (5 + k) as f64;
            let tol = 1e-12 * (1.0 + a.abs() + b.abs() * 30.0);
            prop_assert!((m[0] - exact).abs() <= tol, "step {k}: {} vs {exact}", m[0]);
            // forecast(k) equals k consecutive predictions, bit for bit.
            prop_assert_eq!((m[0], v[0]), (fm[k], fv[k]));
            // Second differences of a line vanish up to rounding.
            prop_assert!(v[0] <= 1e-18 * (1.0 + a * a + b * b) * 1e6);
        }
    }

    #[test]
    fn hold_is_exact_on_constants_and_forecasts_match_predictions(
        c in proptest::collection::vec(-50.0f64..50.0, 1..6), steps in 1usize..12,
    ) {
        let n = c.len();
        let mut p = ZeroOrderHold::new(n, 4).unwrap();
        for seq in 0..3 {
            p.observe(seq, &c).unwrap();
        }
        let (mut fm, mut fv) = (vec![0.0; steps * n], vec![0.0; steps * n]);
        p.forecast(steps, &mut fm, &mut fv).unwrap();
        for k in 0..steps {
            let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
            p.predict_next(3 + k as u64, &mut m, &mut v).unwrap();
            prop_assert_eq!(&m, &c);
            prop_assert_eq!(&v, &vec![0.0; n]);
            prop_assert_eq!(&fm[k * n..(k + 1) * n], &m[..]);
        }
    }
}
