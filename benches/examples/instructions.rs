//! Instruction counts of one predictor's gateway cycle, for callgrind.
//!
//! Wall-clock percentiles on a shared 2-core machine move by 10 % between
//! runs; the instructions executed do not. This driver runs the same cycle
//! as the predictor bench's percentile pass (`observe`, `prepare`,
//! `predict_next`, `correct`) `N` times on the committed operator bundles,
//! each operation in a function of its own, so that
//!
//! ```text
//! cargo build --release -p tactile-benches --example instructions
//! valgrind --tool=callgrind --toggle-collect='*measured*' \
//!     target/release/examples/instructions resnet 2000
//! callgrind_annotate --inclusive=yes callgrind.out.<pid> | grep op_
//! ```
//!
//! gives each operation's instructions (divide by `N`). The first argument
//! is an architecture (a committed operator bundle), `zoh`, `gp-n100`, or
//! a bundle's directory (`target/tactile-table3/bundles/gp-sfv-fc`). Comparing two
//! commits means building this file at each; its API surface (`Bundle`,
//! `OnnxPredictor`, `Predictor`) is the predictor crate's public one.

use std::hint::black_box;
use std::path::Path;

use tactile_predictor::{
    Bundle, Engine, GpConfig, OnlineGpPredictor, OnnxPredictor, Predictor, RefitMode, ZeroOrderHold,
};
use tactile_signal::{Schema, Side};

const CHANNELS: usize = 9;
const WARMUP: u64 = 2_000;

fn row(seq: u64) -> [f64; CHANNELS] {
    let t = seq as f64 * 1e-3;
    let mut r = [0.0; CHANNELS];
    for (c, v) in r.iter_mut().enumerate() {
        let f = 1.0 + c as f64 * 0.37;
        *v = (f * t).sin() * if c >= 6 { 5.0 } else { 0.1 } + 0.01 * (7.3 * f * t).cos();
    }
    r
}

fn predictor(name: &str) -> Box<dyn Predictor> {
    let (arch, tract) = match name.strip_suffix("-tract") {
        Some(arch) => (arch, true),
        None => (name, false),
    };
    match arch {
        "zoh" => return Box::new(ZeroOrderHold::new(CHANNELS, 32).expect("hold")),
        "gp-n100" => {
            let config = GpConfig {
                window: 100,
                lags: 10,
                refit: RefitMode::Off,
                ..GpConfig::default()
            };
            return Box::new(OnlineGpPredictor::new(CHANNELS, config).expect("GP"));
        }
        _ => {}
    }
    // A directory holding a bundle (`make table3`'s) or a committed one by architecture.
    let dir = if Path::new(arch).join("bundle.json").is_file() {
        Path::new(arch).to_path_buf()
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../models/operator-{arch}"))
    };
    let bundle = Bundle::load(&dir, &Schema::paper_default(Side::Operator))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let engine = if tract {
        Engine::Tract
    } else {
        bundle.engine()
    };
    Box::new(OnnxPredictor::with_engine(&bundle, engine).expect("engine"))
}

#[inline(never)]
fn op_observe(p: &mut dyn Predictor, seq: u64, r: &[f64; CHANNELS]) {
    p.observe(seq, black_box(r)).expect("observe");
}
#[inline(never)]
fn op_prepare(p: &mut dyn Predictor) {
    p.prepare().expect("prepare");
}
#[inline(never)]
fn op_predict(p: &mut dyn Predictor, seq: u64, m: &mut [f64], v: &mut [f64]) {
    p.predict_next(seq, m, v).expect("predict");
    black_box((m, v));
}
#[inline(never)]
fn op_correct(p: &mut dyn Predictor, seq: u64, r: &[f64; CHANNELS]) {
    p.correct(seq, black_box(r)).expect("correct");
}

#[inline(never)]
fn measured(p: &mut dyn Predictor, mut seq: u64, cycles: u64) {
    let (mut m, mut v) = ([0.0; CHANNELS], [0.0; CHANNELS]);
    for _ in 0..cycles {
        op_observe(p, seq, &row(seq));
        op_prepare(p);
        op_predict(p, seq + 1, &mut m, &mut v);
        op_correct(p, seq + 1, &row(seq + 1));
        seq += 2;
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "resnet".into());
    let cycles: u64 = args.next().map_or(2_000, |n| n.parse().expect("cycles"));
    let mut p = predictor(&name);
    p.reset();
    for seq in 0..WARMUP {
        p.observe(seq, &row(seq)).expect("observe");
    }
    measured(p.as_mut(), WARMUP, cycles);
    println!("{name}: {cycles} cycles");
}
