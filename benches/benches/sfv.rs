//! Exact Shapley feature values over a table of 2^M scores, single thread.
//!
//! Targets: M = 9 in <= 5 us, M = 20 in <= 200 ms. Two textbook loops run
//! alongside as baselines, so the figures come with ratios from one run:
//! `textbook` walks (mask, absent player) pairs,
//! `strided` makes one pass per player over the (S, S + i) pairs.
//!
//! Every benchmark runs twice: group `sfv` on wall time, group `sfv_cpu` on
//! the benchmark thread's CPU time. On a shared, oversubscribed machine wall
//! time mostly measures the scheduler; CPU time measures the code.

use std::hint::black_box;
use std::time::Duration;

use criterion::measurement::Measurement;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use tactile_benches::ThreadCpuTime;
use tactile_sfv::{Coalition, Parallelism, SamplingOptions, SubsetScores, evaluate_all};

fn names(m: usize) -> Vec<String> {
    (0..m).map(|i| format!("c{i}")).collect()
}

/// A deterministic table shaped like validation accuracies.
fn table(m: usize) -> SubsetScores {
    let v = (0..1usize << m)
        .map(|s| s.count_ones() as f64 / m as f64 * 0.8 + 0.1 * ((s as f64) * 0.618).sin())
        .collect();
    SubsetScores::new(names(m), v).expect("a valid table")
}

fn weights(m: usize) -> Vec<f64> {
    let mut w = vec![1.0 / m as f64; m];
    for s in 1..m {
        w[s] = w[s - 1] * s as f64 / (m - s) as f64;
    }
    w
}

fn textbook(m: usize, v: &[f64]) -> Vec<f64> {
    let w = weights(m);
    let mut phi = vec![0.0; m];
    for (s, &vs) in v.iter().enumerate() {
        let ws = w.get(s.count_ones() as usize).copied().unwrap_or(0.0);
        for (i, p) in phi.iter_mut().enumerate() {
            if s >> i & 1 == 0 {
                *p += ws * (v[s | 1 << i] - vs);
            }
        }
    }
    phi
}

fn strided(m: usize, v: &[f64]) -> Vec<f64> {
    let w = weights(m);
    (0..m)
        .map(|i| {
            let run = 1usize << i;
            let mut acc = 0.0;
            for block in (0..v.len()).step_by(2 * run) {
                for s in block..block + run {
                    acc += w[s.count_ones() as usize] * (v[s + run] - v[s]);
                }
            }
            acc
        })
        .collect()
}

fn exact<M: Measurement>(c: &mut Criterion<M>, name: &str) {
    let mut group = c.benchmark_group(name);
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_millis(1500))
        .sample_size(30);
    for m in [9usize, 12, 16, 20] {
        let scores = table(m);
        let phi = scores.shapley();
        for baseline in [textbook(m, scores.scores()), strided(m, scores.scores())] {
            let gap = baseline
                .iter()
                .zip(phi.values())
                .fold(0.0f64, |g, (a, b)| g.max((a - b).abs()));
            assert!(gap < 1e-9, "a baseline disagrees with shapley() by {gap}");
        }
        group.throughput(Throughput::Elements(1 << m));
        group.bench_with_input(BenchmarkId::new("shapley", m), &scores, |b, s| {
            b.iter(|| black_box(s).shapley())
        });
        if m != 12 {
            group.bench_with_input(BenchmarkId::new("textbook", m), &scores, |b, s| {
                b.iter(|| textbook(m, black_box(s.scores())))
            });
            group.bench_with_input(BenchmarkId::new("strided", m), &scores, |b, s| {
                b.iter(|| strided(m, black_box(s.scores())))
            });
        }
    }
    for m in [9usize, 16] {
        let scores = table(m);
        group.throughput(Throughput::Elements(1 << m));
        group.bench_with_input(BenchmarkId::new("banzhaf", m), &scores, |b, s| {
            b.iter(|| black_box(s).banzhaf())
        });
        group.bench_with_input(
            BenchmarkId::new("interaction_matrix", m),
            &scores,
            |b, s| b.iter(|| black_box(s).interaction_matrix()),
        );
    }
    group.finish();
}

fn oracle<M: Measurement>(c: &mut Criterion<M>, name: &str) {
    let mut group = c.benchmark_group(name);
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_millis(1500))
        .sample_size(30);
    let score = |s: Coalition| s.len() as f64 * 0.1 + (s.bits() as f64 * 0.618).sin() * 0.01;
    group.bench_function("evaluate_all_then_shapley/9", |b| {
        b.iter(|| {
            evaluate_all(names(9), score, Parallelism::Sequential)
                .expect("finite scores")
                .scores()
                .shapley()
        })
    });
    let scores = table(9);
    group.bench_function("sample_permutations/9x1000", |b| {
        b.iter(|| {
            tactile_sfv::sample_permutations(
                names(9),
                |s| scores.score(s).unwrap_or(0.0),
                SamplingOptions::new(1000, 1),
            )
        })
    });
    group.finish();
}

fn wall(c: &mut Criterion) {
    exact(c, "sfv");
    oracle(c, "sfv");
}

fn cpu(c: &mut Criterion<ThreadCpuTime>) {
    exact(c, "sfv_cpu");
    oracle(c, "sfv_cpu");
}

criterion_group!(wall_time, wall);
criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = cpu
}
criterion_main!(wall_time, cpu_time);
