//! The online window's O(n²) updates against batch refits of the same window.

use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tactile_gp::{
    FitOptions, FittedGp, GpError, Hyperparameters, Kernel, MatRef, OnlineGp, OutputScaling,
    TargetScaling,
};

/// Largest |a − b| over max |b|, for matrices of equal shape.
fn rel_diff(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> f64 {
    assert_eq!((a.nrows(), a.ncols()), (b.nrows(), b.ncols()));
    let mut diff = 0.0f64;
    let mut scale = f64::MIN_POSITIVE;
    for i in 0..a.nrows() {
        for j in 0..a.ncols() {
            diff = diff.max((a[(i, j)] - b[(i, j)]).abs());
            scale = scale.max(b[(i, j)].abs());
        }
    }
    diff / scale
}

fn lower(m: MatRef<'_, f64>) -> tactile_gp::Mat<f64> {
    tactile_gp::Mat::from_fn(
        m.nrows(),
        m.ncols(),
        |i, j| if i >= j { m[(i, j)] } else { 0.0 },
    )
}

/// Compares every observable of the online posterior with a batch fit on its window.
fn check_against_refit(gp: &mut OnlineGp, probe: &[Vec<f64>], tol: f64) {
    let batch: FittedGp = gp.to_fitted().expect("batch refit");
    let n = gp.len();
    let l_err = rel_diff(
        lower(gp.cholesky_factor()).as_ref(),
        lower(batch.cholesky_factor()).as_ref(),
    );
    assert!(
        l_err <= tol,
        "Cholesky factor differs from refit by {l_err:e} (n = {n})"
    );
    let lml = gp.log_marginal_likelihood();
    let lml_ref = batch.log_marginal_likelihood();
    assert!(
        (lml - lml_ref).abs() <= tol * lml_ref.abs().max(1.0),
        "log marginal likelihood {lml} vs refit {lml_ref}"
    );
    let p = gp.outputs();
    let mut ws = gp.workspace();
    let mut ws_batch = batch.workspace();
    let (mut m1, mut v1, mut m2, mut v2, mut m3) = (
        vec![0.0; p],
        vec![0.0; p],
        vec![0.0; p],
        vec![0.0; p],
        vec![0.0; p],
    );
    for x in probe {
        gp.predict_one_into(x, &mut ws, &mut m1, &mut v1).unwrap();
        batch
            .predict_one_into(x, &mut ws_batch, &mut m2, &mut v2)
            .unwrap();
        gp.predict_mean_one_into(x, &mut ws, &mut m3).unwrap();
        let scale = m2.iter().fold(1.0f64, |s, v| s.max(v.abs()));
        for c in 0..p {
            assert!(
                (m1[c] - m2[c]).abs() <= tol * scale,
                "mean {} vs refit {}",
                m1[c],
                m2[c]
            );
            assert!(
                (m3[c] - m2[c]).abs() <= tol * scale,
                "alpha mean {} vs refit {}",
                m3[c],
                m2[c]
            );
            // Variances are differences of O(σ_f²) terms: compare at that scale.
            let vs = gp.hyperparameters().signal_variance * gp.output_scaling().scale()[c].powi(2);
            assert!(
                (v1[c] - v2[c]).abs() <= tol * vs,
                "variance {} vs refit {}",
                v1[c],
                v2[c]
            );
        }
    }
    let alpha_ref = batch.alpha().to_owned();
    let a_err = rel_diff(gp.alpha(), alpha_ref.as_ref());
    // α = (K+σ²I)⁻¹Y amplifies rounding by up to cond(K); bound it accordingly.
    assert!(a_err <= tol * 1e3, "alpha differs from refit by {a_err:e}");
}

#[derive(Debug, Clone)]
enum Op {
    Push,
    Pop,
    Replace(usize),
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        4 => Just(Op::Push),
        2 => Just(Op::Pop),
        2 => (0usize..64).prop_map(Op::Replace),
    ]
}

fn kernel() -> impl Strategy<Value = Kernel> {
    prop_oneof![
        Just(Kernel::SquaredExponential),
        Just(Kernel::Matern32),
        Just(Kernel::Matern52),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn every_update_sequence_equals_a_full_refit(
        seed in any::<u64>(),
        kernel in kernel(),
        d in 1usize..6,
        p in 1usize..4,
        capacity in 2usize..24,
        noise in 1e-4f64..1e-1,
        standardise in any::<bool>(),
        ops in prop::collection::vec(op(), 1..60),
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let lengths: Vec<f64> = (0..d).map(|_| rng.random_range(0.5..2.0)).collect();
        let hyper = Hyperparameters::ard(kernel, rng.random_range(0.5..2.0), lengths, noise);
        let scaling = if standardise {
            let offset = (0..p).map(|_| rng.random_range(-3.0..3.0)).collect();
            let scale = (0..p).map(|_| rng.random_range(0.2..4.0)).collect();
            TargetScaling::Fixed(OutputScaling::new(offset, scale).unwrap())
        } else {
            TargetScaling::Identity
        };
        let options = FitOptions { target_scaling: scaling, ..FitOptions::default() };
        let mut gp = OnlineGp::new(hyper, d, p, capacity, options).unwrap();
        let sample = |rng: &mut ChaCha8Rng| -> (Vec<f64>, Vec<f64>) {
            let x: Vec<f64> = (0..d).map(|_| rng.random_range(-2.0..2.0)).collect();
            let s: f64 = x.iter().sum();
            let y = (0..p).map(|c| (s + c as f64).sin() + rng.random_range(-0.1..0.1)).collect();
            (x, y)
        };
        let probe: Vec<Vec<f64>> = (0..3).map(|_| sample(&mut rng).0).collect();
        let mut handles = std::collections::VecDeque::new();
        for op in ops {
            match op {
                Op::Push => {
                    let (x, y) = sample(&mut rng);
                    if handles.len() == capacity {
                        handles.pop_front();
                    }
                    let expected = gp.next_id();
                    let id = gp.push(&x, &y).unwrap();
                    prop_assert_eq!(id, expected);
                    handles.push_back(id);
                }
                Op::Pop => {
                    if handles.is_empty() {
                        prop_assert_eq!(gp.pop_oldest(), Err(GpError::EmptyTrainingSet));
                    } else {
                        prop_assert_eq!(gp.pop_oldest().unwrap(), handles.pop_front().unwrap());
                    }
                }
                Op::Replace(k) => {
                    if !handles.is_empty() {
                        let i = k % handles.len();
                        let y: Vec<f64> = (0..p).map(|_| rng.random_range(-2.0..2.0)).collect();
                        gp.replace_target(handles[i], &y).unwrap();
                        let row: Vec<f64> = gp.targets().row(i).iter().copied().collect();
                        prop_assert_eq!(row, y);
                    }
                }
            }
            prop_assert_eq!(gp.len(), handles.len());
            prop_assert_eq!(gp.oldest(), handles.front().copied());
            if !gp.is_empty() {
                prop_assert!(gp.jitter() == 0.0);
                let tol = 1e-10 * (gp.len() as f64).max(1.0);
                check_against_refit(&mut gp, &probe, tol);
            }
        }
    }
}

#[test]
fn a_long_sliding_window_stays_equal_to_a_refit() {
    let (d, p, capacity) = (8, 3, 50);
    let hyper = Hyperparameters::isotropic(Kernel::Matern52, 1.3, 1.5, 1e-3);
    let mut gp = OnlineGp::new(hyper, d, p, capacity, FitOptions::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let probe: Vec<Vec<f64>> = (0..4)
        .map(|_| (0..d).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    // Many more pushes than the capacity: thousands of evictions, headroom compactions
    // and replacements accumulate rounding, which must stay at the refit's level.
    for step in 0..2000u64 {
        let x: Vec<f64> = (0..d).map(|_| rng.random_range(-1.0..1.0)).collect();
        let y: Vec<f64> = (0..p)
            .map(|c| (x[c] * 2.0).sin() + 0.01 * rng.random_range(-1.0..1.0))
            .collect();
        let id = gp.push(&x, &y).unwrap();
        if step % 3 == 0 {
            let y2: Vec<f64> = y.iter().map(|v| v + 0.05).collect();
            gp.replace_target(id, &y2).unwrap();
        }
    }
    assert_eq!(gp.len(), capacity);
    check_against_refit(&mut gp, &probe, 1e-10 * capacity as f64);
}

#[test]
fn stale_and_future_handles_are_rejected() {
    let hyper = Hyperparameters::isotropic(Kernel::SquaredExponential, 1.0, 1.0, 1e-2);
    let mut gp = OnlineGp::new(hyper, 1, 1, 2, FitOptions::default()).unwrap();
    let a = gp.push(&[0.0], &[1.0]).unwrap();
    let _b = gp.push(&[1.0], &[2.0]).unwrap();
    let _c = gp.push(&[2.0], &[3.0]).unwrap();
    assert_eq!(
        gp.replace_target(a, &[0.0]),
        Err(GpError::UnknownSample {
            id: 0,
            oldest: 1,
            next: 3
        })
    );
    assert!(matches!(
        gp.push(&[f64::NAN], &[0.0]),
        Err(GpError::NonFinite { column: 0, .. })
    ));
    assert!(matches!(
        gp.push(&[0.0, 1.0], &[0.0]),
        Err(GpError::DimensionMismatch { .. })
    ));
    assert_eq!(gp.len(), 2);
}

#[test]
fn an_empty_window_predicts_the_prior() {
    let hyper = Hyperparameters::isotropic(Kernel::Matern32, 2.5, 1.0, 1e-2);
    let scaling = OutputScaling::new(vec![4.0], vec![2.0]).unwrap();
    let options = FitOptions {
        target_scaling: TargetScaling::Fixed(scaling),
        ..FitOptions::default()
    };
    let gp = OnlineGp::new(hyper, 3, 1, 5, options).unwrap();
    let mut ws = gp.workspace();
    let (mut m, mut v) = ([0.0], [0.0]);
    gp.predict_one_into(&[0.1, 0.2, 0.3], &mut ws, &mut m, &mut v)
        .unwrap();
    assert_eq!(m[0], 4.0);
    assert!((v[0] - 2.5 * 4.0).abs() <= 1e-15 * 10.0);
}

#[test]
fn duplicate_inputs_without_noise_escalate_jitter_and_report_it() {
    let hyper = Hyperparameters::isotropic(Kernel::SquaredExponential, 1.0, 1.0, 0.0);
    let mut gp = OnlineGp::new(hyper, 1, 1, 4, FitOptions::default()).unwrap();
    gp.push(&[0.5], &[1.0]).unwrap();
    assert_eq!(gp.jitter(), 0.0);
    gp.push(&[0.5], &[1.1]).unwrap();
    assert!(
        gp.jitter() > 0.0,
        "the repeated input must have needed jitter"
    );
    let batch = gp.to_fitted().unwrap();
    assert_eq!(batch.jitter(), gp.jitter());
}

#[test]
fn a_window_built_from_more_samples_than_fit_keeps_the_newest() {
    let n = 30;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let x = tactile_gp::Mat::from_fn(n, 2, |_, _| rng.random_range(-1.0f64..1.0));
    let y = tactile_gp::Mat::from_fn(n, 2, |i, c| x[(i, c)].sin() * 3.0 + 1.0);
    let hyper = Hyperparameters::isotropic(Kernel::Matern52, 1.0, 0.8, 1e-3);
    let mut gp = OnlineGp::from_samples(
        hyper,
        x.as_ref(),
        y.as_ref(),
        20,
        FitOptions::standardised(),
    )
    .unwrap();
    assert_eq!(gp.len(), 20);
    assert_eq!(gp.oldest().unwrap().get(), 10);
    assert_eq!(gp.newest().unwrap().get(), 29);
    assert_eq!(gp.inputs(), x.as_ref().subrows(10, 20));
    // Standardisation comes from the kept window only.
    let kept = y.as_ref().subrows(10, 20);
    let mean0 = (0..20).map(|i| kept[(i, 0)]).sum::<f64>() / 20.0;
    assert!((gp.output_scaling().offset()[0] - mean0).abs() <= 1e-14 * mean0.abs().max(1.0));
    let probe = vec![vec![0.1, -0.2]];
    check_against_refit(&mut gp, &probe, 1e-12);
}
