//! Agreement with scikit-learn's `GaussianProcessRegressor` (fixed kernels,
//! `optimizer=None`) on fixtures written by `tests/fixtures/make_fixtures.py`.

use std::path::PathBuf;

use serde_json::Value;
use tactile_gp::{FitOptions, GpRegressor, Hyperparameters, Kernel, Mat, MatRef};

const TOL: f64 = 1e-9;

struct Fixture {
    name: String,
    json: Value,
}

fn fixtures() -> Vec<Fixture> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let mut out = Vec::new();
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("reading {}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    entries.sort();
    for path in entries {
        let text = std::fs::read_to_string(&path).expect("fixture readable");
        let json: Value = serde_json::from_str(&text).expect("fixture is JSON");
        out.push(Fixture {
            name: path.file_stem().unwrap().to_string_lossy().into_owned(),
            json,
        });
    }
    assert!(
        out.len() >= 5,
        "expected the five committed fixtures in {}",
        dir.display()
    );
    out
}

fn matrix(v: &Value) -> Mat<f64> {
    let rows: Vec<Vec<f64>> = v
        .as_array()
        .expect("matrix is an array")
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

/// `|a − b| ≤ tol · max(|b|, scale)` where `scale` is the largest magnitude of the
/// reference quantity, so that entries near zero are compared at the quantity's scale.
fn assert_close(what: &str, name: &str, actual: &[f64], expected: &[f64]) {
    assert_eq!(actual.len(), expected.len(), "{name}: {what} length");
    let scale = expected.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (i, (a, e)) in actual.iter().zip(expected).enumerate() {
        let bound = TOL * e.abs().max(scale).max(f64::MIN_POSITIVE);
        assert!(
            (a - e).abs() <= bound,
            "{name}: {what}[{i}] = {a:e}, scikit-learn {e:e}, |diff| {:e} > {bound:e}",
            (a - e).abs()
        );
    }
}

fn flatten(m: MatRef<'_, f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect()
}

fn model(f: &Fixture) -> (GpRegressor, Mat<f64>, Mat<f64>, Mat<f64>) {
    let j = &f.json;
    let kernel = match j["kernel"].as_str().unwrap() {
        "squared-exponential" => Kernel::SquaredExponential,
        "matern32" => Kernel::Matern32,
        "matern52" => Kernel::Matern52,
        other => panic!("{}: unknown kernel {other}", f.name),
    };
    let hyper = Hyperparameters::ard(
        kernel,
        j["signal_variance"].as_f64().unwrap(),
        vector(&j["length_scales"]),
        j["noise_variance"].as_f64().unwrap(),
    );
    let options = if j["normalize_y"].as_bool().unwrap() {
        FitOptions::standardised()
    } else {
        FitOptions::default()
    };
    (
        GpRegressor::new(hyper, options),
        matrix(&j["x_train"]),
        matrix(&j["y_train"]),
        matrix(&j["x_test"]),
    )
}

#[test]
fn batch_mean_and_std_match_scikit_learn() {
    for f in fixtures() {
        let (reg, x, y, xt) = model(&f);
        let gp = reg.fit(x.as_ref(), y.as_ref()).expect("fit");
        assert_eq!(gp.jitter(), 0.0, "{}: no jitter needed", f.name);
        let pred = gp.predict(xt.as_ref()).expect("predict");
        let white = f.json["noise_mode"] == "white";
        let noise = gp.observation_noise();
        let std = Mat::from_fn(xt.nrows(), gp.outputs(), |t, c| {
            let v = pred.variance[(t, c)] + if white { noise[c] } else { 0.0 };
            v.sqrt()
        });
        assert_close(
            "mean",
            &f.name,
            &flatten(pred.mean.as_ref()),
            &flatten(matrix(&f.json["mean"]).as_ref()),
        );
        assert_close(
            "std",
            &f.name,
            &flatten(std.as_ref()),
            &flatten(matrix(&f.json["std"]).as_ref()),
        );
    }
}

#[test]
fn single_point_predictions_match_scikit_learn() {
    for f in fixtures() {
        let (reg, x, y, xt) = model(&f);
        let gp = reg.fit(x.as_ref(), y.as_ref()).expect("fit");
        let white = f.json["noise_mode"] == "white";
        let noise = gp.observation_noise();
        let p = gp.outputs();
        let mut ws = gp.workspace();
        let (mut mean, mut var, mut mean_only) = (vec![0.0; p], vec![0.0; p], vec![0.0; p]);
        let (mut means, mut stds) = (Vec::new(), Vec::new());
        for t in 0..xt.nrows() {
            let point: Vec<f64> = (0..xt.ncols()).map(|j| xt[(t, j)]).collect();
            gp.predict_one_into(&point, &mut ws, &mut mean, &mut var)
                .expect("predict one");
            gp.predict_mean_one_into(&point, &mut ws, &mut mean_only)
                .expect("mean one");
            assert_close("mean-only", &f.name, &mean_only, &mean);
            means.extend_from_slice(&mean);
            stds.extend(
                var.iter()
                    .zip(&noise)
                    .map(|(v, n)| (v + if white { *n } else { 0.0 }).sqrt()),
            );
        }
        assert_close(
            "mean",
            &f.name,
            &means,
            &flatten(matrix(&f.json["mean"]).as_ref()),
        );
        assert_close(
            "std",
            &f.name,
            &stds,
            &flatten(matrix(&f.json["std"]).as_ref()),
        );
    }
}

#[test]
fn joint_covariance_matches_scikit_learn() {
    for f in fixtures() {
        let (reg, x, y, xt) = model(&f);
        let gp = reg.fit(x.as_ref(), y.as_ref()).expect("fit");
        let joint = gp.predict_joint(xt.as_ref()).expect("joint");
        let white = f.json["noise_mode"] == "white";
        let noise = gp.observation_noise();
        let covs = f.json["cov"].as_array().unwrap();
        for (c, expected) in covs.iter().enumerate() {
            let mut cov = joint.covariance_of_output(c).expect("output");
            if white {
                for t in 0..cov.nrows() {
                    cov[(t, t)] += noise[c];
                }
            }
            assert_close(
                "covariance",
                &f.name,
                &flatten(cov.as_ref()),
                &flatten(matrix(expected).as_ref()),
            );
        }
        assert_close(
            "mean",
            &f.name,
            &flatten(joint.mean.as_ref()),
            &flatten(matrix(&f.json["mean"]).as_ref()),
        );
    }
}

#[test]
fn log_marginal_likelihood_and_gradient_match_scikit_learn() {
    for f in fixtures() {
        let (reg, x, y, _) = model(&f);
        let gp = reg.fit(x.as_ref(), y.as_ref()).expect("fit");
        let lml = gp.log_marginal_likelihood_with_gradient();
        let expected = f.json["log_marginal_likelihood"].as_f64().unwrap();
        assert_close(
            "log marginal likelihood",
            &f.name,
            &[lml.value],
            &[expected],
        );
        assert_close(
            "log marginal likelihood",
            &f.name,
            &[gp.log_marginal_likelihood()],
            &[expected],
        );
        // scikit-learn's theta has the noise only when it is a WhiteKernel.
        let sk = vector(&f.json["log_marginal_likelihood_gradient"]);
        let ours = if f.json["noise_mode"] == "white" {
            lml.gradient.clone()
        } else {
            lml.gradient[..lml.gradient.len() - 1].to_vec()
        };
        // The gradient is a sum of O(n²) terms of either sign; compare at its norm.
        let norm = sk.iter().map(|g| g * g).sum::<f64>().sqrt();
        for (i, (a, e)) in ours.iter().zip(&sk).enumerate() {
            assert!(
                (a - e).abs() <= 1e-9 * norm.max(1.0),
                "{}: gradient[{i}] = {a:e}, scikit-learn {e:e}",
                f.name
            );
        }
        assert_eq!(ours.len(), sk.len(), "{}: gradient length", f.name);
        let theta = vector(&f.json["theta"]);
        let ours_theta = gp.hyperparameters().to_log_vector();
        assert_close("theta", &f.name, &ours_theta[..theta.len()], &theta);
    }
}
