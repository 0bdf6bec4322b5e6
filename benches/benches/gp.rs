//! Gaussian-process latency: fit, single-point prediction, the online sliding window
//! against a full refit, and the marginal likelihood with its gradient.
//!
//! Targets: predict mean + variance at n = 100, d = 60 in <= 10 us; a
//! sliding-window update at n = 100 in <= 100 us and >= 10x faster than a refit.
//! Outputs p = 9 (one side's channels); inputs d = 10 · 9 = 90 is the paper's window.

use std::hint::black_box;
use std::time::Duration;

use criterion::measurement::Measurement;
use criterion::{BenchmarkGroup, BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tactile_benches::ThreadCpuTime;
use tactile_gp::{
    FitOptions, GpRegressor, Hyperparameters, Kernel, Mat, OnlineGp, OptimiseOptions,
};

const OUTPUTS: usize = 9;

/// Smooth synthetic data: inputs in [-1, 1]^d, targets sin of random projections.
fn data(n: usize, d: usize, seed: u64) -> (Mat<f64>, Mat<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x = Mat::from_fn(n, d, |_, _| rng.random_range(-1.0..1.0));
    let w = Mat::from_fn(d, OUTPUTS, |_, _| {
        rng.random_range(-1.0..1.0) / (d as f64).sqrt()
    });
    let xw = &x * &w;
    let y = Mat::from_fn(n, OUTPUTS, |i, c| (2.0 * xw[(i, c)]).sin());
    (x, y)
}

fn hyper(d: usize) -> Hyperparameters {
    Hyperparameters::ard(
        Kernel::SquaredExponential,
        1.0,
        vec![(d as f64).sqrt(); d],
        1e-3,
    )
}

fn row(m: &Mat<f64>, i: usize) -> Vec<f64> {
    (0..m.ncols()).map(|j| m[(i, j)]).collect()
}

fn fit(c: &mut Criterion) {
    let mut g = c.benchmark_group("gp_fit");
    for d in [10, 60, 90] {
        for n in [50, 100, 200, 500] {
            let (x, y) = data(n, d, 1);
            let reg = GpRegressor::new(hyper(d), FitOptions::standardised());
            g.bench_with_input(BenchmarkId::new(format!("d{d}"), n), &n, |b, _| {
                b.iter(|| {
                    reg.fit(black_box(x.as_ref()), black_box(y.as_ref()))
                        .unwrap()
                })
            });
        }
    }
    g.finish();

    let mut g = c.benchmark_group("gp_optimise");
    g.sample_size(10);
    for (n, d) in [(50, 10), (100, 10)] {
        let (x, y) = data(n, d, 2);
        let iso = Hyperparameters::isotropic(Kernel::SquaredExponential, 1.0, 1.0, 1e-2);
        let reg = GpRegressor::new(iso, FitOptions::standardised());
        let options = OptimiseOptions {
            restarts: 0,
            ..OptimiseOptions::default()
        };
        g.bench_function(BenchmarkId::new(format!("isotropic_d{d}"), n), |b| {
            b.iter(|| reg.optimise(x.as_ref(), y.as_ref(), &options).unwrap())
        });
    }
    g.finish();
}

/// Registers single-point predict, mean only and mean + variance, at
/// `n` training points in `d` dimensions.
fn predict_one<M: Measurement>(g: &mut BenchmarkGroup<'_, M>, n: usize, d: usize) {
    let (x, y) = data(n, d, 3);
    let (xt, _) = data(64, d, 4);
    let gp = GpRegressor::new(hyper(d), FitOptions::standardised())
        .fit(x.as_ref(), y.as_ref())
        .unwrap();
    let queries: Vec<Vec<f64>> = (0..xt.nrows()).map(|i| row(&xt, i)).collect();
    let mut ws = gp.workspace();
    let (mut mean, mut var) = ([0.0; OUTPUTS], [0.0; OUTPUTS]);
    let mut k = 0;
    g.bench_function(BenchmarkId::new(format!("mean_d{d}"), n), |b| {
        b.iter(|| {
            k = (k + 1) % queries.len();
            gp.predict_mean_one_into(black_box(&queries[k]), &mut ws, &mut mean)
                .unwrap();
            black_box(&mean);
        })
    });
    g.bench_function(BenchmarkId::new(format!("mean_var_d{d}"), n), |b| {
        b.iter(|| {
            k = (k + 1) % queries.len();
            gp.predict_one_into(black_box(&queries[k]), &mut ws, &mut mean, &mut var)
                .unwrap();
            black_box((&mean, &var));
        })
    });
}

fn predict(c: &mut Criterion) {
    let mut g = c.benchmark_group("gp_predict_one");
    for (n, d) in [
        (50, 60),
        (100, 10),
        (100, 60),
        (100, 90),
        (200, 60),
        (500, 60),
    ] {
        predict_one(&mut g, n, d);
    }
    g.finish();
}

fn window(c: &mut Criterion) {
    let mut g = c.benchmark_group("gp_window");
    for (n, d) in [(100, 60), (100, 90)] {
        let (x, y) = data(n + 1000, d, 5);
        let samples: Vec<(Vec<f64>, Vec<f64>)> =
            (0..x.nrows()).map(|i| (row(&x, i), row(&y, i))).collect();
        let options = FitOptions::standardised();
        let init_x = x.as_ref().subrows(0, n);
        let init_y = y.as_ref().subrows(0, n);
        let mut gp = OnlineGp::from_samples(hyper(d), init_x, init_y, n, options.clone()).unwrap();
        let mut k = n;
        // A push onto the full window evicts the oldest first: one push + pop.
        g.bench_function(BenchmarkId::new(format!("push_pop_d{d}"), n), |b| {
            b.iter(|| {
                k = if k + 1 >= samples.len() { n } else { k + 1 };
                let (xs, ys) = &samples[k];
                black_box(gp.push(black_box(xs), black_box(ys)).unwrap());
            })
        });
        g.bench_function(BenchmarkId::new(format!("replace_newest_d{d}"), n), |b| {
            b.iter(|| {
                let (_, ys) = &samples[k];
                let newest = gp.newest().expect("the window is full");
                gp.replace_target(newest, black_box(ys)).unwrap();
            })
        });
        let reg = GpRegressor::new(hyper(d), options.clone());
        g.bench_function(BenchmarkId::new(format!("refit_d{d}"), n), |b| {
            b.iter(|| {
                reg.fit(black_box(gp.inputs()), black_box(gp.targets()))
                    .unwrap()
            })
        });
    }
    g.finish();
}

fn likelihood(c: &mut Criterion) {
    let mut g = c.benchmark_group("gp_log_marginal_likelihood");
    for (n, d) in [(50, 10), (100, 60), (200, 60)] {
        let (x, y) = data(n, d, 6);
        let reg = GpRegressor::new(hyper(d), FitOptions::standardised());
        let gp = reg.fit(x.as_ref(), y.as_ref()).unwrap();
        g.bench_function(BenchmarkId::new(format!("gradient_d{d}"), n), |b| {
            b.iter(|| black_box(gp.log_marginal_likelihood_with_gradient()))
        });
        g.bench_function(BenchmarkId::new(format!("fit_and_gradient_d{d}"), n), |b| {
            b.iter(|| {
                let gp = reg
                    .fit(black_box(x.as_ref()), black_box(y.as_ref()))
                    .unwrap();
                black_box(gp.log_marginal_likelihood_with_gradient())
            })
        });
    }
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_millis(1500))
}

/// Single-point predict at the target size (n = 100, d = 60) on the
/// thread's CPU time: the figure the <= 10 us target is checked against on
/// this shared machine, next to the wall-time group above.
fn predict_cpu(c: &mut Criterion<ThreadCpuTime>) {
    let mut g = c.benchmark_group("gp_predict_one_cpu");
    predict_one(&mut g, 100, 60);
    g.finish();
}

criterion_group! {
    name = gp;
    config = config();
    targets = fit, predict, window, likelihood
}
criterion_group! {
    name = gp_cpu;
    config = config().with_measurement(ThreadCpuTime);
    targets = predict_cpu
}
criterion_main!(gp, gp_cpu);
