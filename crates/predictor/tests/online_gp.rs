//! The online GP predictor against a batch GP fitted from scratch on the
//! pairs of the (corrected) history.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tactile_gp::{FitOptions, GpRegressor, MatRef, TargetScaling};
use tactile_predictor::{
    GpConfig, GpTarget, OnlineGpPredictor, PredictError, Predictor, RefitMode,
};

const CHANNELS: usize = 3;

fn signal(seq: u64, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let t = seq as f64 * 0.05;
    vec![
        t.sin() + 0.01 * rng.random::<f64>(),
        2.0 * (0.7 * t).cos(),
        0.5 * (1.3 * t).sin() + 0.2 * t.cos() + 0.01 * rng.random::<f64>(),
    ]
}

/// The batch reference: pairs `(samples t−W..t−1 of the input columns,
/// standardised as the predictor does; sample t)` for the predictor's pair
/// targets (with increment targets: the increments of samples t−W..t−1 and
/// of sample t), fitted with its hyperparameters and target scaling,
/// queried at the newest `W` samples (plus the newest sample for
/// increments). Returns (mean, latent variance + noise).
fn reference(p: &OnlineGpPredictor, history: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let lags = p.config().lags;
    let increments = p.config().target == GpTarget::Increment;
    let (mu, sd) = p.feature_standardisation();
    let columns = p.input_columns();
    let value = |i: usize, c: usize| {
        if increments {
            history[i][c] - history[i - 1][c]
        } else {
            history[i][c]
        }
    };
    let features = |end: usize| -> Vec<f64> {
        let mut x = Vec::new();
        for i in end + 1 - lags..=end {
            for (j, &c) in columns.iter().enumerate() {
                x.push((value(i, c) - mu[j]) / sd[j]);
            }
        }
        x
    };
    let targets: Vec<u64> = p.pair_targets().collect();
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for &t in &targets {
        xs.extend(features(t as usize - 1));
        ys.extend((0..CHANNELS).map(|c| value(t as usize, c)));
    }
    let d = lags * columns.len();
    let x = MatRef::from_row_major_slice(&xs, targets.len(), d);
    let y = MatRef::from_row_major_slice(&ys, targets.len(), CHANNELS);
    let options = FitOptions {
        target_scaling: TargetScaling::Fixed(p.gp().output_scaling().clone()),
        ..FitOptions::default()
    };
    let fitted = GpRegressor::new(p.hyperparameters().clone(), options)
        .fit(x, y)
        .unwrap();
    let mut ws = fitted.workspace();
    let (mut mean, mut var) = (vec![0.0; CHANNELS], vec![0.0; CHANNELS]);
    fitted
        .predict_one_into(&features(history.len() - 1), &mut ws, &mut mean, &mut var)
        .unwrap();
    for (v, noise) in var.iter_mut().zip(fitted.observation_noise()) {
        *v += noise;
    }
    if increments {
        for (m, last) in mean.iter_mut().zip(&history[history.len() - 1]) {
            *m += last;
        }
    }
    (mean, var)
}

fn close(a: &[f64], b: &[f64], what: &str, seq: u64) {
    for (c, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= 1e-9 * (1.0 + y.abs()),
            "{what}[{c}] at sample {seq}: online {x} vs batch {y}"
        );
    }
}

/// Drives the predictor through real samples, predictions and late
/// corrections of every lateness class, checking each prediction against
/// the batch reference.
/// `prepare`: call [`Predictor::prepare`] after every real and every
/// corrected sample, as the gateway does with `predict-ahead`; a prediction
/// prepared before the history or the window changed must not be used.
fn run(refit: RefitMode, seed: u64, prepare: bool) -> usize {
    run_with(refit, seed, prepare, GpTarget::Increment)
        + run_with(refit, seed, prepare, GpTarget::Level)
}

fn run_with(refit: RefitMode, seed: u64, prepare: bool, target: GpTarget) -> usize {
    let config = GpConfig {
        target,
        window: 40,
        lags: 3,
        refit_every: 10,
        refit,
        train_lag: 4,
        min_pairs: 8,
        length_scale: 1.5,
        ..GpConfig::default()
    };
    let lag = config.train_lag as u64;
    let mut p = OnlineGpPredictor::new(CHANNELS, config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut history: Vec<Vec<f64>> = Vec::new();
    let mut truth: Vec<Vec<f64>> = Vec::new();
    let mut pending: Vec<u64> = Vec::new();
    let mut checked = 0;
    for seq in 0..260u64 {
        let real = signal(seq, &mut rng);
        truth.push(real.clone());
        // Late truths of every class: before, at and after the training lag.
        pending.retain(|&s| {
            let lateness = seq - s;
            let due = match s % 3 {
                0 => lateness == 2,
                1 => lateness == lag,
                _ => lateness == lag + 3,
            };
            if due {
                p.correct(s, &truth[s as usize]).unwrap();
                history[s as usize] = truth[s as usize].clone();
                if prepare {
                    let _ = p.prepare();
                }
            }
            !due && lateness < lag + 3
        });
        let warm = seq > 30;
        if warm && rng.random::<f64>() < 0.3 {
            let (want_mean, want_var) = reference(&p, &history);
            let (mut m, mut v) = (vec![0.0; CHANNELS], vec![0.0; CHANNELS]);
            p.predict_next(seq, &mut m, &mut v).unwrap();
            close(&m, &want_mean, "mean", seq);
            close(&v, &want_var, "variance", seq);
            assert!(v.iter().all(|&v| v > 0.0));
            history.push(m);
            pending.push(seq);
            checked += 1;
        } else {
            p.observe(seq, &real).unwrap();
            history.push(real);
            if prepare {
                let _ = p.prepare();
            }
        }
    }
    assert!(checked > 40, "only {checked} predictions checked");
    if refit == RefitMode::Inline {
        assert!(p.refits() > 10, "only {} refits", p.refits());
    }
    checked
}

#[test]
fn online_predictions_equal_a_batch_fit_with_fixed_hyperparameters() {
    run(RefitMode::Off, 1, false);
}

#[test]
fn predictions_prepared_ahead_equal_a_batch_fit_with_fixed_hyperparameters() {
    run(RefitMode::Off, 3, true);
}

#[test]
fn predictions_prepared_ahead_equal_a_batch_fit_across_refits() {
    run(RefitMode::Inline, 4, true);
}

#[test]
fn online_predictions_equal_a_batch_fit_across_refits() {
    run(RefitMode::Inline, 2, false);
}

#[test]
fn forecast_equals_consecutive_predictions_and_changes_nothing() {
    let config = GpConfig {
        window: 30,
        lags: 2,
        refit: RefitMode::Off,
        train_lag: 0,
        min_pairs: 5,
        ..GpConfig::default()
    };
    let mut p = OnlineGpPredictor::new(CHANNELS, config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for seq in 0..40 {
        p.observe(seq, &signal(seq, &mut rng)).unwrap();
    }
    let (mut fm, mut fv) = (vec![0.0; 5 * CHANNELS], vec![0.0; 5 * CHANNELS]);
    p.forecast(5, &mut fm, &mut fv).unwrap();
    let (mut again, mut again_v) = (fm.clone(), fv.clone());
    p.forecast(5, &mut again, &mut again_v).unwrap();
    assert_eq!((&fm, &fv), (&again, &again_v));
    for k in 0..5 {
        let (mut m, mut v) = (vec![0.0; CHANNELS], vec![0.0; CHANNELS]);
        p.predict_next(40 + k as u64, &mut m, &mut v).unwrap();
        assert_eq!(&m[..], &fm[k * CHANNELS..(k + 1) * CHANNELS]);
        assert_eq!(&v[..], &fv[k * CHANNELS..(k + 1) * CHANNELS]);
    }
}

#[test]
fn background_refits_are_applied_by_later_observations() {
    let config = GpConfig {
        window: 30,
        lags: 2,
        refit: RefitMode::Background,
        min_pairs: 5,
        ..GpConfig::default()
    };
    let mut p = OnlineGpPredictor::new(CHANNELS, config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut seq = 0;
    // The worker answers eventually; bounded so a lost result fails the test
    // instead of hanging it.
    while p.refits() == 0 && seq < 200_000 {
        p.observe(seq, &signal(seq, &mut rng)).unwrap();
        seq += 1;
        if seq % 50 == 0 {
            std::thread::yield_now();
        }
    }
    assert!(p.refits() > 0, "no refit applied after {seq} samples");
}

#[test]
fn too_little_history_is_reported() {
    let mut p = OnlineGpPredictor::new(CHANNELS, GpConfig::default()).unwrap();
    let (mut m, mut v) = (vec![0.0; CHANNELS], vec![0.0; CHANNELS]);
    p.observe(0, &[0.0; CHANNELS]).unwrap();
    assert!(matches!(
        p.predict_next(1, &mut m, &mut v),
        Err(PredictError::NotEnoughHistory { .. })
    ));
}
