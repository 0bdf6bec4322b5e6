//! Per-call latency (p50, p99, p99.9, max) of every predictor at batch 1,
//! recorded into an HDR histogram: `cargo run --release -p
//! tactile-predictor --example latency`. The criterion bench
//! `benches/benches/predictor.rs` measures the same calls.

use std::path::{Path, PathBuf};
use std::time::Instant;

use hdrhistogram::Histogram;
use tactile_predictor::{
    GpConfig, LinearExtrapolation, OnlineGpPredictor, OnnxPredictor, Predictor, RefitMode,
    ZeroOrderHold,
};
use tactile_signal::{Schema, Side};

const CHANNELS: usize = 9;
const WARMUP: u64 = 2_000;
const SAMPLES: u64 = 20_000;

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
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models"),
    }
}

fn predictors() -> Vec<(&'static str, Box<dyn Predictor>)> {
    let schema = Schema::paper_default(Side::Operator);
    let mut out: Vec<(&'static str, Box<dyn Predictor>)> = vec![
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
    ];
    for (name, arch) in [("fc", "fc"), ("resnet", "resnet"), ("lstm", "lstm")] {
        let dir = models_dir().join(format!("operator-{arch}"));
        match OnnxPredictor::load(&dir, &schema) {
            Ok(p) => out.push((name, Box::new(p))),
            Err(e) => eprintln!("skipping {name}: {} ({e})", dir.display()),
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

fn main() {
    println!("predictor latency, batch 1, {SAMPLES} calls each (ns):");
    for (name, mut p) in predictors() {
        let mut predict = Histogram::<u64>::new(3).expect("histogram");
        let mut observe = Histogram::<u64>::new(3).expect("histogram");
        let mut seq = warm(p.as_mut());
        let (mut m, mut v) = ([0.0; CHANNELS], [0.0; CHANNELS]);
        for _ in 0..SAMPLES {
            let r = row(seq);
            let t0 = Instant::now();
            p.observe(seq, &r).expect("observe");
            let t1 = Instant::now();
            p.predict_next(seq + 1, &mut m, &mut v).expect("predict");
            let t2 = Instant::now();
            p.correct(seq + 1, &row(seq + 1)).expect("correct");
            observe.saturating_record((t1 - t0).as_nanos() as u64);
            predict.saturating_record((t2 - t1).as_nanos() as u64);
            seq += 2;
        }
        for (what, h) in [("predict", &predict), ("observe", &observe)] {
            println!(
                "  {name:>8} {what:<8} p50 {:>8} p99 {:>8} p99.9 {:>8} max {:>9}",
                h.value_at_quantile(0.5),
                h.value_at_quantile(0.99),
                h.value_at_quantile(0.999),
                h.max()
            );
        }
    }
}
