//! Latency of each predictor at batch 1 on the paper's 9-channel schema:
//! zero-order hold, linear extrapolation, the online GP (window n = 100
//! pairs, W = 10 lags), and the committed FC, ResNet and LSTM bundles,
//! each on its default engine (the static plan; `fc`, `resnet`, `lstm`)
//! and on tract's plan (`fc-tract`, ...), in the same run.
//!
//! Criterion reports means and medians; for p50/p99 a first pass records
//! every call's latency into an HDR histogram and prints one line per
//! predictor and operation:
//!
//! * `prepare`: the prediction computed ahead of its deadline, as the
//!   gateway does after forwarding a real sample (FC/ResNet: one network
//!   run at batch 1; GP: the posterior at the next features; others:
//!   nothing);
//! * `predict`: `predict_next` at the deadline after `prepare` (FC/ResNet,
//!   GP: a copy; LSTM: a row copy plus one streaming step feeding the
//!   provisional sample);
//! * `observe`: a real sample arriving (LSTM: one streaming step; GP: the
//!   O(n²) window update);
//! * `correct`: the late true sample replacing the prediction.
//!
//! Bundles are read from `models/<side>-<arch>/` (or `TACTILE_MODELS_DIR`);
//! a missing bundle is skipped with a message. `TACTILE_BENCH_BUNDLES=DIR`
//! adds every bundle in a subdirectory of `DIR`, named by it, on its
//! default engine: `make table3` trains one per method and architecture
//! there, so the table has each method's network shape (GP+SFV's fewer
//! inputs). The percentiles are also
//! written to `target/tactile-latency/predictor.json` (see
//! `tactile_benches::latency_dir`), which `tactile report` reads for its
//! inference-time table.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group};
use hdrhistogram::Histogram;
use tactile_benches::{LatencyRecord, Percentiles, thread_cpu_time};
use tactile_predictor::{
    Bundle, DEFAULT_HALF_LIFE, Engine, FallbackChain, GpConfig, LinearExtrapolation,
    OnlineGpPredictor, OnnxPredictor, Predictor, RefitMode, Selection, VarianceBound,
    ZeroOrderHold,
};
use tactile_signal::{Schema, Side};

const CHANNELS: usize = 9;
const WARMUP: u64 = 2_000;
const SAMPLES: u64 = 20_000;
/// Wall time per predictor for the percentile pass (the inline-refit GP
/// would take minutes for all `SAMPLES`).
const BUDGET: std::time::Duration = std::time::Duration::from_secs(10);

fn row(seq: u64) -> [f64; CHANNELS] {
    let t = seq as f64 * 1e-3;
    let mut r = [0.0; CHANNELS];
    for (c, v) in r.iter_mut().enumerate() {
        let f = 1.0 + c as f64 * 0.37;
        *v = (f * t).sin() * if c >= 6 { 5.0 } else { 0.1 } + 0.01 * (7.3 * f * t).cos();
    }
    r
}

fn models_dir() -> PathBuf {
    match std::env::var_os("TACTILE_MODELS_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../models"),
    }
}

fn predictors() -> Vec<(String, Box<dyn Predictor>)> {
    let schema = Schema::paper_default(Side::Operator);
    let mut out: Vec<(&str, Box<dyn Predictor>)> = vec![
        (
            "zoh",
            Box::new(ZeroOrderHold::new(CHANNELS, 32).expect("valid hold")),
        ),
        (
            "linear",
            Box::new(LinearExtrapolation::new(CHANNELS, 32).expect("valid line")),
        ),
        (
            "gp-n100",
            Box::new(
                OnlineGpPredictor::new(
                    CHANNELS,
                    GpConfig {
                        window: 100,
                        lags: 10,
                        refit: RefitMode::Off,
                        ..GpConfig::default()
                    },
                )
                .expect("valid GP"),
            ),
        ),
        (
            // The paper's refit every 10 samples, inline: every 10th
            // `observe` carries one hyperparameter optimisation, so its
            // p99 is the refit's cost (the gateway runs it in the background).
            "gp-refit",
            Box::new(
                OnlineGpPredictor::new(
                    CHANNELS,
                    GpConfig {
                        window: 100,
                        lags: 10,
                        refit: RefitMode::Inline,
                        refit_every: 10,
                        ..GpConfig::default()
                    },
                )
                .expect("valid GP"),
            ),
        ),
    ];
    // Each network on the static plan (the default) and on tract's plan.
    for (arch, on_tract) in [
        ("fc", "fc-tract"),
        ("resnet", "resnet-tract"),
        ("lstm", "lstm-tract"),
    ] {
        let dir = models_dir().join(format!("operator-{arch}"));
        let bundle = match Bundle::load(&dir, &schema) {
            Ok(bundle) => bundle,
            Err(e) => {
                eprintln!("skipping {arch}: {} ({e})", dir.display());
                continue;
            }
        };
        for (name, engine) in [(arch, bundle.engine()), (on_tract, Engine::Tract)] {
            match OnnxPredictor::with_engine(&bundle, engine) {
                Ok(p) => out.push((name, Box::new(p))),
                Err(e) => eprintln!("skipping {name}: {e}"),
            }
        }
    }
    // The same members chained each way, so the difference is what the
    // online selection adds to a miss (every member predicts, its prediction
    // is kept for scoring, then the per-channel choice, weighting or
    // combination; `stacked` also refits its gains at each late truth).
    for (name, select) in [
        ("chain-first", Selection::First),
        ("chain-lowest-error", Selection::LowestError),
        ("chain-inverse-error", Selection::InverseError),
        ("chain-stacked", Selection::Stacked),
    ] {
        let mut members: Vec<Box<dyn Predictor>> = Vec::new();
        if let Ok(p) = OnnxPredictor::load(models_dir().join("operator-fc"), &schema) {
            members.push(Box::new(p));
        }
        members.push(Box::new(
            LinearExtrapolation::new(CHANNELS, 32).expect("valid line"),
        ));
        members.push(Box::new(
            ZeroOrderHold::new(CHANNELS, 32).expect("valid hold"),
        ));
        let chain = FallbackChain::new(members, VarianceBound::Scalar(f64::MAX))
            .and_then(|c| c.with_selection(select, DEFAULT_HALF_LIFE))
            .expect("chain");
        out.push((name, Box::new(chain)));
    }
    let mut out: Vec<_> = out.into_iter().map(|(n, p)| (n.to_owned(), p)).collect();
    if let Some(dir) = std::env::var_os("TACTILE_BENCH_BUNDLES") {
        out.extend(extra_bundles(Path::new(&dir), &schema));
    }
    out
}

/// Every bundle in a subdirectory of `dir`, in name order, on its default
/// engine; one that does not load is skipped with a message.
fn extra_bundles(dir: &Path, schema: &Schema) -> Vec<(String, Box<dyn Predictor>)> {
    let mut dirs: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(entries) => entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("bundle.json").is_file())
            .collect(),
        Err(e) => {
            eprintln!("TACTILE_BENCH_BUNDLES: {}: {e}", dir.display());
            return Vec::new();
        }
    };
    dirs.sort();
    let mut out: Vec<(String, Box<dyn Predictor>)> = Vec::new();
    for path in dirs {
        let name = path
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        match OnnxPredictor::load(&path, schema) {
            Ok(p) => out.push((name, Box::new(p))),
            Err(e) => eprintln!("skipping {}: {e}", path.display()),
        }
    }
    out
}

/// Fills the predictor's history (and the GP's window) with real samples.
fn warm(p: &mut dyn Predictor) -> u64 {
    p.reset();
    for seq in 0..WARMUP {
        p.observe(seq, &row(seq)).expect("observe");
    }
    WARMUP
}

/// The clock of a percentile pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Clock {
    /// Elapsed time: what the haptic loop sees, preemption included.
    Wall,
    /// CPU time of this thread: the code's own cost on a shared machine.
    /// Reading it is a system call (~0.1-0.3 us here), which the figures
    /// include: meaningful for the network and GP operations, not for ZOH.
    ThreadCpu,
}

impl Clock {
    /// The time on this clock; wall time counts from `origin`.
    fn now(self, origin: Instant) -> Duration {
        match self {
            Clock::Wall => origin.elapsed(),
            Clock::ThreadCpu => thread_cpu_time(),
        }
    }
    fn name(self) -> &'static str {
        match self {
            Clock::Wall => "wall",
            Clock::ThreadCpu => "thread_cpu",
        }
    }
}

const OPERATIONS: [&str; 4] = ["observe", "prepare", "predict", "correct"];

/// One pass over `p` under `clock`: a histogram per operation, and the calls made.
fn measure(p: &mut dyn Predictor, clock: Clock) -> ([Histogram<u64>; 4], u64) {
    // Bounded (1 ns to 10 s) so that no sample is ever clamped.
    let histogram = || Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3).expect("bounds");
    let mut hists = [(); 4].map(|()| histogram());
    let mut seq = warm(p);
    let (mut m, mut v) = ([0.0; CHANNELS], [0.0; CHANNELS]);
    let started = Instant::now();
    let mut calls = 0;
    while calls < SAMPLES && started.elapsed() < BUDGET {
        calls += 1;
        let (r, late) = (row(seq), row(seq + 1));
        let t0 = clock.now(started);
        p.observe(seq, black_box(&r)).expect("observe");
        let t1 = clock.now(started);
        p.prepare().expect("prepare");
        let t2 = clock.now(started);
        p.predict_next(seq + 1, &mut m, &mut v).expect("predict");
        black_box((&m, &v));
        let t3 = clock.now(started);
        p.correct(seq + 1, black_box(&late)).expect("correct");
        let t4 = clock.now(started);
        for (h, d) in hists.iter_mut().zip([t1 - t0, t2 - t1, t3 - t2, t4 - t3]) {
            h.saturating_record((d.as_nanos() as u64).max(1));
        }
        seq += 2;
    }
    (hists, calls)
}

fn percentiles() {
    println!("predictor latency, batch 1, up to {SAMPLES} calls or {BUDGET:?} each (ns):");
    let mut record = LatencyRecord::default();
    for (name, mut p) in predictors() {
        for clock in [Clock::Wall, Clock::ThreadCpu] {
            let (hists, calls) = measure(p.as_mut(), clock);
            for (what, h) in OPERATIONS.iter().zip(&hists) {
                let figures = Percentiles {
                    calls,
                    p50: h.value_at_quantile(0.5),
                    p99: h.value_at_quantile(0.99),
                    p999: h.value_at_quantile(0.999),
                    max: h.max(),
                };
                println!(
                    "  {name:>8} {what:<8} {:<10} p50 {:>8} p99 {:>8} p99.9 {:>8} max {:>9} ({calls} calls)",
                    clock.name(),
                    figures.p50,
                    figures.p99,
                    figures.p999,
                    figures.max
                );
                record.add(&name, what, clock.name(), figures);
            }
        }
    }
    record.write("predictor");
}

fn bench_predictors(c: &mut Criterion) {
    let mut group = c.benchmark_group("predictor");
    for (name, mut p) in predictors() {
        let mut seq = warm(p.as_mut());
        let (mut m, mut v) = ([0.0; CHANNELS], [0.0; CHANNELS]);
        // One real sample, then the prediction of the next one (which
        // arrives late and corrects it, keeping the history real).
        group.bench_function(format!("{name}/observe+predict+correct"), |b| {
            b.iter(|| {
                p.observe(seq, &row(seq)).expect("observe");
                p.predict_next(seq + 1, &mut m, &mut v).expect("predict");
                p.correct(seq + 1, &row(seq + 1)).expect("correct");
                seq += 2;
                black_box(&m);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_predictors);

fn main() {
    percentiles();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
