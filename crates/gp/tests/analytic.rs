//! Closed-form posteriors, residuals, gradients against finite differences, errors and
//! serialisation.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tactile_gp::{
    FitOptions, FittedGp, GpError, GpRegressor, Hyperparameters, JitterPolicy, Kernel, Mat, MatRef,
};

const LN_2PI: f64 = 1.837_877_066_409_345_5;

fn random_data(n: usize, d: usize, p: usize, seed: u64) -> (Mat<f64>, Mat<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x = Mat::from_fn(n, d, |_, _| rng.random_range(-2.0..2.0));
    let y = Mat::from_fn(n, p, |i, c| {
        (0..d)
            .map(|j| x[(i, j)] * (1.0 + (j + c) as f64 * 0.3))
            .sum::<f64>()
            .sin()
            + c as f64
    });
    (x, y)
}

/// Textbook kernel evaluation, written independently of the crate's.
fn reference_kernel(h: &Hyperparameters, a: &[f64], b: &[f64]) -> f64 {
    let r2: f64 = a
        .iter()
        .zip(b)
        .enumerate()
        .map(|(j, (u, v))| {
            let l = if h.length_scales.len() == 1 {
                h.length_scales[0]
            } else {
                h.length_scales[j]
            };
            ((u - v) / l).powi(2)
        })
        .sum();
    let r = r2.sqrt();
    h.signal_variance
        * match h.kernel {
            Kernel::SquaredExponential => (-0.5 * r2).exp(),
            Kernel::Matern32 => (1.0 + 3f64.sqrt() * r) * (-(3f64.sqrt()) * r).exp(),
            Kernel::Matern52 => {
                (1.0 + 5f64.sqrt() * r + 5.0 * r2 / 3.0) * (-(5f64.sqrt()) * r).exp()
            }
            _ => unreachable!("kernel added without a reference formula"),
        }
}

fn row(m: MatRef<'_, f64>, i: usize) -> Vec<f64> {
    (0..m.ncols()).map(|j| m[(i, j)]).collect()
}

#[test]
fn one_training_point_gives_the_textbook_posterior() {
    let (sf2, ell, sn2, y0) = (1.5, 0.8, 0.1, 2.0);
    for kernel in [
        Kernel::SquaredExponential,
        Kernel::Matern32,
        Kernel::Matern52,
    ] {
        let h = Hyperparameters::isotropic(kernel, sf2, ell, sn2);
        let gp = GpRegressor::new(h.clone(), FitOptions::default())
            .fit(
                MatRef::from_row_major_slice(&[0.0], 1, 1),
                MatRef::from_row_major_slice(&[y0], 1, 1),
            )
            .unwrap();
        let k = reference_kernel(&h, &[0.0], &[0.5]);
        let (mut m, mut v) = ([0.0], [0.0]);
        gp.predict_one_into(&[0.5], &mut gp.workspace(), &mut m, &mut v)
            .unwrap();
        let mean = k / (sf2 + sn2) * y0;
        let var = sf2 - k * k / (sf2 + sn2);
        assert!(
            (m[0] - mean).abs() <= 4.0 * f64::EPSILON * mean.abs(),
            "{kernel:?} mean"
        );
        assert!(
            (v[0] - var).abs() <= 8.0 * f64::EPSILON * sf2,
            "{kernel:?} variance"
        );
        let lml = -0.5 * y0 * y0 / (sf2 + sn2) - 0.5 * (sf2 + sn2).ln() - 0.5 * LN_2PI;
        assert!((gp.log_marginal_likelihood() - lml).abs() <= 8.0 * f64::EPSILON * lml.abs());
    }
}

#[test]
fn two_training_points_match_the_explicit_two_by_two_inverse() {
    let h = Hyperparameters::isotropic(Kernel::Matern52, 0.7, 1.3, 0.05);
    let xs = [-0.4, 0.9];
    let ys = [1.0, -0.5];
    let gp = GpRegressor::new(h.clone(), FitOptions::default())
        .fit(
            MatRef::from_row_major_slice(&xs, 2, 1),
            MatRef::from_row_major_slice(&ys, 2, 1),
        )
        .unwrap();
    let k01 = reference_kernel(&h, &[xs[0]], &[xs[1]]);
    let a = h.signal_variance + h.noise_variance;
    let det = a * a - k01 * k01;
    let inv = [[a / det, -k01 / det], [-k01 / det, a / det]];
    let star = 0.3;
    let ks = [
        reference_kernel(&h, &[xs[0]], &[star]),
        reference_kernel(&h, &[xs[1]], &[star]),
    ];
    let mut mean = 0.0;
    let mut quad = 0.0;
    for i in 0..2 {
        for j in 0..2 {
            mean += ks[i] * inv[i][j] * ys[j];
            quad += ks[i] * inv[i][j] * ks[j];
        }
    }
    let (mut m, mut v) = ([0.0], [0.0]);
    gp.predict_one_into(&[star], &mut gp.workspace(), &mut m, &mut v)
        .unwrap();
    assert!((m[0] - mean).abs() <= 16.0 * f64::EPSILON * mean.abs().max(1.0));
    assert!((v[0] - (h.signal_variance - quad)).abs() <= 16.0 * f64::EPSILON * h.signal_variance);
}

#[test]
fn the_posterior_mean_interpolates_noise_free_training_targets() {
    let (x, y) = random_data(12, 2, 2, 3);
    let h = Hyperparameters::isotropic(Kernel::Matern32, 1.0, 1.0, 1e-12);
    let gp = GpRegressor::new(h, FitOptions::standardised())
        .fit(x.as_ref(), y.as_ref())
        .unwrap();
    let pred = gp.predict(x.as_ref()).unwrap();
    for i in 0..12 {
        for c in 0..2 {
            assert!(
                (pred.mean[(i, c)] - y[(i, c)]).abs() <= 1e-6,
                "row {i} output {c}"
            );
            assert!(pred.variance[(i, c)] <= 1e-6);
        }
    }
}

/// `(K + σ²I) α − Y` relative to `n · eps · ‖K + σ²I‖ · ‖α‖` (max norms), with K built
/// by the reference kernel.
#[test]
fn alpha_solves_the_regularised_system_to_rounding() {
    for (s, kernel) in [
        Kernel::SquaredExponential,
        Kernel::Matern32,
        Kernel::Matern52,
    ]
    .into_iter()
    .enumerate()
    {
        let (n, d, p) = (60, 4, 3);
        let (x, y) = random_data(n, d, p, 10 + s as u64);
        let h = Hyperparameters::ard(kernel, 1.2, vec![0.9, 1.4, 2.0, 1.1], 1e-4);
        let gp = GpRegressor::new(h.clone(), FitOptions::standardised())
            .fit(x.as_ref(), y.as_ref())
            .unwrap();
        let alpha = gp.alpha();
        let scaling = gp.output_scaling();
        let kmat = Mat::from_fn(n, n, |i, j| {
            reference_kernel(&h, &row(x.as_ref(), i), &row(x.as_ref(), j))
                + if i == j { h.noise_variance } else { 0.0 }
        });
        let k_norm = kmat.norm_max();
        let a_norm = alpha.norm_max();
        let ka = &kmat * alpha;
        let mut worst = 0.0f64;
        for i in 0..n {
            for c in 0..p {
                let ystd = (y[(i, c)] - scaling.offset()[c]) / scaling.scale()[c];
                worst = worst.max((ka[(i, c)] - ystd).abs());
            }
        }
        let bound = n as f64 * f64::EPSILON * k_norm * a_norm;
        assert!(worst <= bound, "{kernel:?}: residual {worst:e} > {bound:e}");
    }
}

fn lml_at(reg_h: &Hyperparameters, x: MatRef<'_, f64>, y: MatRef<'_, f64>, theta: &[f64]) -> f64 {
    let h = Hyperparameters::from_log_vector(reg_h.kernel, theta).unwrap();
    GpRegressor::new(h, FitOptions::standardised())
        .fit(x, y)
        .unwrap()
        .log_marginal_likelihood()
}

#[test]
fn the_gradient_matches_central_differences() {
    let cases = [
        (Kernel::SquaredExponential, vec![1.1]),
        (Kernel::SquaredExponential, vec![0.8, 1.5, 2.2]),
        (Kernel::Matern32, vec![1.3]),
        (Kernel::Matern32, vec![0.7, 1.9, 1.2]),
        (Kernel::Matern52, vec![0.9]),
        (Kernel::Matern52, vec![1.6, 0.6, 1.0]),
    ];
    for (s, (kernel, lengths)) in cases.into_iter().enumerate() {
        let (x, y) = random_data(25, 3, 2, 40 + s as u64);
        let h = Hyperparameters::ard(kernel, 0.8, lengths, 0.03);
        let gp: FittedGp = GpRegressor::new(h.clone(), FitOptions::standardised())
            .fit(x.as_ref(), y.as_ref())
            .unwrap();
        let analytic = gp.log_marginal_likelihood_with_gradient();
        assert_eq!(analytic.value, gp.log_marginal_likelihood());
        let theta = h.to_log_vector();
        let step = 1e-5;
        for i in 0..theta.len() {
            let (mut up, mut down) = (theta.clone(), theta.clone());
            up[i] += step;
            down[i] -= step;
            let fd = (lml_at(&h, x.as_ref(), y.as_ref(), &up)
                - lml_at(&h, x.as_ref(), y.as_ref(), &down))
                / (2.0 * step);
            let g = analytic.gradient[i];
            assert!(
                (g - fd).abs() <= 1e-6 * g.abs().max(1.0),
                "{kernel:?} θ[{i}]: analytic {g:e}, finite difference {fd:e}"
            );
        }
    }
}

#[test]
fn bad_inputs_are_reported_with_their_location() {
    let h = Hyperparameters::isotropic(Kernel::SquaredExponential, 1.0, 1.0, 0.1);
    let reg = GpRegressor::new(h.clone(), FitOptions::default());
    let empty = Mat::<f64>::zeros(0, 2);
    assert_eq!(
        reg.fit(empty.as_ref(), Mat::<f64>::zeros(0, 1).as_ref())
            .unwrap_err(),
        GpError::EmptyTrainingSet
    );

    let mut x = Mat::<f64>::zeros(4, 2);
    let y = Mat::<f64>::zeros(3, 1);
    assert!(matches!(
        reg.fit(x.as_ref(), y.as_ref()),
        Err(GpError::DimensionMismatch {
            expected: 4,
            actual: 3,
            ..
        })
    ));
    x[(2, 1)] = f64::NAN;
    let err = reg
        .fit(x.as_ref(), Mat::<f64>::zeros(4, 1).as_ref())
        .unwrap_err();
    assert!(
        matches!(
            err,
            GpError::NonFinite {
                what: "training inputs",
                row: 2,
                column: 1,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("row 2, column 1"), "{err}");
    let mut yy = Mat::<f64>::zeros(4, 2);
    yy[(3, 1)] = f64::INFINITY;
    let xx = Mat::<f64>::zeros(4, 2);
    assert!(matches!(
        reg.fit(xx.as_ref(), yy.as_ref()),
        Err(GpError::NonFinite {
            what: "training targets",
            row: 3,
            column: 1,
            ..
        })
    ));

    let gp = reg
        .fit(
            Mat::from_fn(3, 2, |i, j| (i + j) as f64).as_ref(),
            Mat::<f64>::zeros(3, 1).as_ref(),
        )
        .unwrap();
    let mut ws = gp.workspace();
    let (mut m, mut v) = ([0.0], [0.0]);
    assert!(matches!(
        gp.predict_one_into(&[0.0], &mut ws, &mut m, &mut v),
        Err(GpError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        gp.predict_one_into(&[0.0, f64::NAN], &mut ws, &mut m, &mut v),
        Err(GpError::NonFinite { column: 1, .. })
    ));
    assert!(matches!(
        gp.predict_one_into(&[0.0, 1.0], &mut ws, &mut [0.0; 2], &mut v),
        Err(GpError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        gp.predict(Mat::<f64>::zeros(2, 3).as_ref()),
        Err(GpError::DimensionMismatch { .. })
    ));
}

#[test]
fn hyperparameters_are_validated_before_use() {
    let check = |h: Hyperparameters, d| h.check(d).unwrap_err();
    let base = Hyperparameters::ard(Kernel::Matern32, 1.0, vec![1.0, 2.0], 0.1);
    assert!(base.check(2).is_ok());
    assert!(matches!(
        check(base.clone(), 3),
        GpError::InvalidHyperparameter {
            name: "length-scales",
            ..
        }
    ));
    let mut h = base.clone();
    h.length_scales[1] = -1.0;
    assert!(matches!(
        check(h, 2),
        GpError::InvalidHyperparameter {
            name: "length-scales",
            index: 1,
            ..
        }
    ));
    let mut h = base.clone();
    h.signal_variance = 0.0;
    assert!(matches!(
        check(h, 2),
        GpError::InvalidHyperparameter {
            name: "signal-variance",
            ..
        }
    ));
    let mut h = base.clone();
    h.noise_variance = f64::NAN;
    assert!(matches!(
        check(h, 2),
        GpError::InvalidHyperparameter {
            name: "noise-variance",
            ..
        }
    ));
    let reg = GpRegressor::new(base, FitOptions::default());
    assert!(matches!(
        reg.fit(
            Mat::<f64>::zeros(2, 5).as_ref(),
            Mat::<f64>::zeros(2, 1).as_ref()
        ),
        Err(GpError::InvalidHyperparameter { .. })
    ));
}

#[test]
fn a_singular_kernel_matrix_gets_jitter_or_a_typed_error() {
    // Three copies of one input and zero noise: K has rank one.
    let x = Mat::from_fn(3, 1, |_, _| 0.25);
    let y = Mat::from_fn(3, 1, |i, _| i as f64);
    let h = Hyperparameters::isotropic(Kernel::SquaredExponential, 1.0, 1.0, 0.0);
    let gp = GpRegressor::new(h.clone(), FitOptions::default())
        .fit(x.as_ref(), y.as_ref())
        .unwrap();
    assert!(
        gp.jitter() > 0.0 && gp.jitter() <= 1e-4,
        "jitter {}",
        gp.jitter()
    );
    let strict = FitOptions {
        jitter: JitterPolicy {
            first: 1e-10,
            growth: 10.0,
            max: 0.0,
        },
        ..FitOptions::default()
    };
    let err = GpRegressor::new(h, strict)
        .fit(x.as_ref(), y.as_ref())
        .unwrap_err();
    assert!(
        matches!(err, GpError::NotPositiveDefinite { index: 1, .. }),
        "{err}"
    );
}

#[test]
fn saved_hyperparameters_rebuild_the_same_model() {
    let (x, y) = random_data(20, 3, 2, 77);
    let h = Hyperparameters::ard(Kernel::Matern52, 1.7, vec![0.5, 1.5, 2.5], 0.02);
    let gp = GpRegressor::new(h, FitOptions::standardised())
        .fit(x.as_ref(), y.as_ref())
        .unwrap();
    let json = serde_json::to_string(gp.hyperparameters()).unwrap();
    assert!(
        json.contains("\"kernel\":\"matern52\"") && json.contains("signal-variance"),
        "{json}"
    );
    let loaded: Hyperparameters = serde_json::from_str(&json).unwrap();
    assert_eq!(&loaded, gp.hyperparameters());
    let again = GpRegressor::new(loaded, FitOptions::standardised())
        .fit(x.as_ref(), y.as_ref())
        .unwrap();
    let (a, b) = (
        gp.predict(x.as_ref()).unwrap(),
        again.predict(x.as_ref()).unwrap(),
    );
    assert_eq!(a.mean, b.mean);
    assert_eq!(a.variance, b.variance);
    let bad = json.replace("\"kernel\"", "\"colour\":1,\"kernel\"");
    assert!(
        serde_json::from_str::<Hyperparameters>(&bad).is_err(),
        "unknown fields are rejected"
    );
    let options = serde_json::to_string(&FitOptions::standardised()).unwrap();
    assert_eq!(
        serde_json::from_str::<FitOptions>(&options).unwrap(),
        FitOptions::standardised()
    );
}

#[test]
fn posterior_variances_are_never_negative_and_the_covariance_is_symmetric() {
    let (x, y) = random_data(30, 2, 1, 5);
    let h = Hyperparameters::isotropic(Kernel::SquaredExponential, 1.0, 3.0, 1e-10);
    let gp = GpRegressor::new(h, FitOptions::default())
        .fit(x.as_ref(), y.as_ref())
        .unwrap();
    let xt = Mat::from_fn(40, 2, |i, j| {
        x[(i % 30, j)] + if i >= 30 { 0.01 } else { 0.0 }
    });
    let joint = gp.predict_joint(xt.as_ref()).unwrap();
    let pred = gp.predict(xt.as_ref()).unwrap();
    for a in 0..40 {
        assert!(pred.variance[(a, 0)] >= 0.0);
        assert!(joint.covariance[(a, a)] >= 0.0);
        for b in 0..40 {
            let (u, v) = (joint.covariance[(a, b)], joint.covariance[(b, a)]);
            assert!(
                (u - v).abs() <= 64.0 * f64::EPSILON,
                "asymmetric at ({a}, {b})"
            );
        }
    }
}
