//! Marginal-likelihood maximisation: against scikit-learn's optimum, determinism, bounds.

use std::path::PathBuf;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use tactile_gp::{
    FitOptions, GpRegressor, HyperparameterBounds, Hyperparameters, Kernel, Mat, OnlineGp,
    OptimiseOptions,
};

fn matrix(v: &Value) -> Mat<f64> {
    let rows: Vec<Vec<f64>> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect();
    Mat::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn vector(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn reaches_at_least_the_likelihood_scikit_learn_reaches_from_the_same_start() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/optimum/se_ard_white_normalized.json");
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let (x, y) = (matrix(&json["x_train"]), matrix(&json["y_train"]));
    let start = Hyperparameters::from_log_vector(
        Kernel::SquaredExponential,
        &vector(&json["initial_theta"]),
    )
    .unwrap();
    let reg = GpRegressor::new(start, FitOptions::standardised());
    let options = OptimiseOptions {
        restarts: 0,
        ..OptimiseOptions::default()
    };
    let (gp, report) = reg.optimise(x.as_ref(), y.as_ref(), &options).unwrap();
    let sk = json["log_marginal_likelihood"].as_f64().unwrap();
    let ours = gp.log_marginal_likelihood();
    assert!(
        ours >= sk - 1e-6 * sk.abs(),
        "ours {ours} < scikit-learn {sk}"
    );
    assert_eq!(report.starts[report.best].log_marginal_likelihood, ours);
    let theta = gp.hyperparameters().to_log_vector();
    for (i, (a, b)) in theta.iter().zip(vector(&json["theta"])).enumerate() {
        assert!(
            (a - b).abs() <= 1e-3 * b.abs().max(1.0),
            "θ[{i}]: ours {a}, scikit-learn {b}"
        );
    }
    // At an interior optimum the gradient vanishes.
    let g = gp.log_marginal_likelihood_with_gradient().gradient;
    assert!(
        g.iter().all(|v| v.abs() <= 1e-3),
        "gradient at the optimum {g:?}"
    );
}

fn data(seed: u64) -> (Mat<f64>, Mat<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x = Mat::from_fn(30, 2, |_, _| rng.random_range(-2.0f64..2.0));
    let y = Mat::from_fn(30, 1, |i, _| {
        (1.5 * x[(i, 0)]).sin() + 0.1 * x[(i, 1)] + 0.05 * rng.random_range(-1.0..1.0)
    });
    (x, y)
}

#[test]
fn multi_start_is_deterministic_and_never_worse_than_the_initial_point() {
    let (x, y) = data(1);
    let start = Hyperparameters::ard(Kernel::Matern52, 1.0, vec![1.0, 1.0], 0.1);
    let reg = GpRegressor::new(start.clone(), FitOptions::standardised());
    let initial = reg
        .fit(x.as_ref(), y.as_ref())
        .unwrap()
        .log_marginal_likelihood();
    let options = OptimiseOptions {
        restarts: 3,
        seed: 42,
        ..OptimiseOptions::default()
    };
    let (gp1, r1) = reg.optimise(x.as_ref(), y.as_ref(), &options).unwrap();
    let (gp2, r2) = reg.optimise(x.as_ref(), y.as_ref(), &options).unwrap();
    assert_eq!(r1, r2);
    assert_eq!(gp1.hyperparameters(), gp2.hyperparameters());
    assert_eq!(r1.starts.len(), 4);
    assert_eq!(r1.starts[0].initial, start.to_log_vector());
    assert!(gp1.log_marginal_likelihood() > initial);
    for s in &r1.starts {
        assert!(s.log_marginal_likelihood <= gp1.log_marginal_likelihood());
    }
    let other = OptimiseOptions {
        seed: 43,
        ..options
    };
    let (_, r3) = reg.optimise(x.as_ref(), y.as_ref(), &other).unwrap();
    assert_ne!(
        r1.starts[1].initial, r3.starts[1].initial,
        "the seed drives the restarts"
    );
}

#[test]
fn bounds_are_respected_and_equal_bounds_fix_a_parameter() {
    let (x, y) = data(2);
    let start = Hyperparameters::isotropic(Kernel::SquaredExponential, 1.0, 1.0, 0.05);
    let reg = GpRegressor::new(start, FitOptions::standardised());
    let options = OptimiseOptions {
        bounds: HyperparameterBounds {
            signal_variance: (0.5, 0.8),
            length_scale: (3.0, 10.0),
            noise_variance: (0.05, 0.05),
        },
        restarts: 2,
        ..OptimiseOptions::default()
    };
    let (gp, report) = reg.optimise(x.as_ref(), y.as_ref(), &options).unwrap();
    let h = gp.hyperparameters();
    assert!((0.5..=0.8).contains(&h.signal_variance), "{h:?}");
    assert!(
        (3.0 * (1.0 - 1e-12)..=10.0 * (1.0 + 1e-12)).contains(&h.length_scales[0]),
        "{h:?}"
    );
    assert!((h.noise_variance - 0.05).abs() <= 1e-15, "{h:?}");
    // The unconstrained optimum has a shorter length scale, so the bound binds.
    assert!((h.length_scales[0] - 3.0).abs() <= 1e-9, "{h:?}");
    assert!(report.starts.iter().all(|s| s.converged), "{report:?}");
    let bad = OptimiseOptions {
        bounds: HyperparameterBounds {
            length_scale: (2.0, 1.0),
            ..HyperparameterBounds::default()
        },
        ..OptimiseOptions::default()
    };
    assert!(reg.optimise(x.as_ref(), y.as_ref(), &bad).is_err());
}

#[test]
fn an_online_window_refits_its_hyperparameters_from_its_own_samples() {
    let (x, y) = data(3);
    let start = Hyperparameters::isotropic(Kernel::Matern32, 5.0, 5.0, 0.5);
    let mut gp = OnlineGp::from_samples(
        start,
        x.as_ref(),
        y.as_ref(),
        30,
        FitOptions::standardised(),
    )
    .unwrap();
    let before = gp.log_marginal_likelihood();
    let report = gp
        .refit_hyperparameters(&OptimiseOptions::default())
        .unwrap();
    assert!(gp.log_marginal_likelihood() > before);
    assert_eq!(
        gp.log_marginal_likelihood(),
        report.starts[report.best].log_marginal_likelihood
    );
    let batch = gp.to_fitted().unwrap();
    assert!((batch.log_marginal_likelihood() - gp.log_marginal_likelihood()).abs() <= 1e-9);
}
