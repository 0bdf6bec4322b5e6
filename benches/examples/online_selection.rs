//! Online per-channel selection from late truths, replayed on the real trace.
//!
//! The operator side of IoTactileSim's `sDB.txt` (from `../shared/data/`,
//! or the path given as the first argument) streams through each predictor
//! as the gateway drives it: a sample lost to the link (Gilbert-Elliott
//! bursts: a burst starts with probability `p`, ends with 0.3, so the mean
//! loss is `p / (p + 0.3)`) is predicted at its deadline and its true
//! sample arrives `LATE` samples later, when it corrects the history (and
//! scores the members of the selecting chain). Each predictor sees the
//! same losses. Scored over the validation and the test split (15 % each,
//! at the end; the history before each is the stream's warm-up): NRMSE per
//! channel, the RMS error of the substitutes over the channel's
//! training-split standard deviation. The rules' settings (half-life,
//! `WEIGHT_RATIO`, `STACK_HALF_LIFE`, `STACK_RIDGE`) are fixed in the
//! predictor crate; which rule to use is a
//! question for the validation table, the test table reports it.
//!
//! Predictors: each member alone (the committed operator FC, ResNet and
//! LSTM bundles, trained on this trace's training split; the online GP with
//! inline refits, so the run is deterministic; linear; hold) and the chain
//! of all of them with `select = "lowest-error"`, `"inverse-error"` and
//! `"stacked"` (the default half-life; the hold last, the stack's anchor).
//! Loss seeds vary the losses; the table gives mean ± std over them.
//!
//! `cargo run --release -p tactile-benches --example online_selection [-- sDB.txt]`;
//! the figures are also written to `target/tactile-latency/online-selection.json`.

use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tactile_predictor::{
    DEFAULT_HALF_LIFE, FallbackChain, GpConfig, LinearExtrapolation, OnlineGpPredictor,
    OnnxPredictor, Predictor, RefitMode, Selection, VarianceBound, ZeroOrderHold,
};
use tactile_signal::{Schema, Side, Split, SplitFractions, Trace, read_iotactilesim};

const LATE: u64 = 5;
const SEEDS: u64 = 5;
const END_BURST: f64 = 0.3;
/// Mean losses and the burst-start probability giving each.
const LOSSES: [f64; 2] = [0.10, 0.30];

fn members(schema: &Schema) -> Vec<(String, Box<dyn Predictor>)> {
    let n = schema.len();
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut out: Vec<(String, Box<dyn Predictor>)> = Vec::new();
    for arch in ["resnet", "fc", "lstm"] {
        let dir = models.join(format!("operator-{arch}"));
        match OnnxPredictor::load(&dir, schema) {
            Ok(p) => out.push((arch.to_owned(), Box::new(p))),
            Err(e) => eprintln!("skipping {}: {e}", dir.display()),
        }
    }
    let gp = GpConfig {
        refit: RefitMode::Inline,
        ..GpConfig::default()
    };
    out.push((
        "gp".into(),
        Box::new(OnlineGpPredictor::new(n, gp).expect("GP")),
    ));
    out.push((
        "linear".into(),
        Box::new(LinearExtrapolation::new(n, 32).expect("line")),
    ));
    out.push((
        "zoh".into(),
        Box::new(ZeroOrderHold::new(n, 32).expect("hold")),
    ));
    out
}

/// Per range of `scored`, the squared error sums per channel and the substitute count.
fn replay(
    p: &mut dyn Predictor,
    t: &Trace,
    scored: &[std::ops::Range<usize>],
    loss: f64,
    seed: u64,
) -> Vec<(Vec<f64>, usize)> {
    let n = t.channels();
    let start_burst = loss * END_BURST / (1.0 - loss);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut in_burst = false;
    let mut late = std::collections::VecDeque::new();
    let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
    let mut sums = vec![(vec![0.0; n], 0); scored.len()];
    for k in 0..t.len() as u64 {
        while late.front().is_some_and(|&s| s + LATE <= k) {
            let s: u64 = late.pop_front().expect("a late sample");
            p.correct(s, t.row(s as usize)).expect("correct");
        }
        in_burst = if in_burst {
            !rng.random_bool(END_BURST)
        } else {
            rng.random_bool(start_burst)
        };
        // The first second is always delivered: every member fills its window.
        if in_burst && k >= 1000 {
            p.prepare().expect("prepare");
            p.predict_next(k, &mut m, &mut v).expect("predict");
            late.push_back(k);
            for (range, (sq, count)) in scored.iter().zip(&mut sums) {
                if range.contains(&(k as usize)) {
                    *count += 1;
                    for c in 0..n {
                        sq[c] += (m[c] - t.row(k as usize)[c]).powi(2);
                    }
                }
            }
        } else {
            p.observe(k, t.row(k as usize)).expect("observe");
        }
    }
    sums
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/iotactilesim/sDB.txt")
        });
    let trace = read_iotactilesim(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let schema = Schema::paper_default(Side::Operator);
    let split = Split::chronological(trace.len(), SplitFractions::default()).expect("split");
    let n = trace.channels();
    let std: Vec<f64> = (0..n)
        .map(|c| {
            let col = &trace.column(c)[split.train.clone()];
            let mean = col.iter().sum::<f64>() / col.len() as f64;
            (col.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / col.len() as f64).sqrt()
        })
        .collect();
    let names: Vec<String> = members(&schema).into_iter().map(|(name, _)| name).collect();
    let rules = [
        ("lowest-error", Selection::LowestError),
        ("inverse-error", Selection::InverseError),
        ("stacked", Selection::Stacked),
    ];
    let mut subjects: Vec<String> = names.clone();
    subjects.extend(rules.iter().map(|(name, _)| name.to_string()));
    let parts = [
        ("validation", split.validation.clone()),
        ("test", split.test.clone()),
    ];
    let mut doc = serde_json::Map::new();
    for loss in LOSSES {
        // nrmse[part][subject][seed][channel]
        let mut nrmse = vec![vec![vec![vec![0.0; n]; SEEDS as usize]; subjects.len()]; parts.len()];
        for seed in 0..SEEDS {
            for (s, subject) in subjects.iter().enumerate() {
                let mut p: Box<dyn Predictor> = match rules.iter().find(|(name, _)| name == subject)
                {
                    Some(&(_, rule)) => {
                        let all = members(&schema).into_iter().map(|(_, p)| p).collect();
                        Box::new(
                            FallbackChain::new(all, VarianceBound::Scalar(f64::MAX))
                                .and_then(|c| c.with_selection(rule, DEFAULT_HALF_LIFE))
                                .expect("chain"),
                        )
                    }
                    None => {
                        members(&schema)
                            .into_iter()
                            .find(|(name, _)| name == subject)
                            .expect("member")
                            .1
                    }
                };
                let ranges: Vec<_> = parts.iter().map(|(_, r)| r.clone()).collect();
                let sums = replay(p.as_mut(), &trace, &ranges, loss, seed);
                for (part, (sq, count)) in sums.iter().enumerate() {
                    for c in 0..n {
                        nrmse[part][s][seed as usize][c] =
                            (sq[c] / (*count).max(1) as f64).sqrt() / std[c];
                    }
                }
            }
        }
        let mut by_part = serde_json::Map::new();
        for (part, (part_name, _)) in parts.iter().enumerate() {
            println!(
                "\nloss {:.0} % (bursts), truths {LATE} samples late, {SEEDS} loss seeds; NRMSE on the {part_name} split",
                loss * 100.0
            );
            print!("| predictor |");
            for c in schema.names() {
                print!(" {c} |");
            }
            println!(" mean |");
            println!("|---{}|---|", "|---".repeat(n));
            let mut table = serde_json::Map::new();
            for (s, subject) in subjects.iter().enumerate() {
                let stat = |f: &dyn Fn(&[f64]) -> f64| -> (f64, f64) {
                    let per: Vec<f64> = nrmse[part][s].iter().map(|row| f(row)).collect();
                    let mean = per.iter().sum::<f64>() / per.len() as f64;
                    let var = per.iter().map(|x| (x - mean).powi(2)).sum::<f64>()
                        / (per.len() - 1).max(1) as f64;
                    (mean, var.sqrt())
                };
                print!("| {subject} |");
                let mut cells = Vec::new();
                for c in 0..n {
                    let (m, sd) = stat(&|row: &[f64]| row[c]);
                    print!(" {m:.4} ± {sd:.4} |");
                    cells.push(serde_json::json!({"mean": m, "std": sd}));
                }
                let (m, sd) = stat(&|row: &[f64]| row.iter().sum::<f64>() / row.len() as f64);
                println!(" {m:.4} ± {sd:.4} |");
                table.insert(
                    subject.clone(),
                    serde_json::json!({"channels": cells, "mean": {"mean": m, "std": sd}, "per_seed": nrmse[part][s]}),
                );
            }
            by_part.insert(part_name.to_string(), serde_json::Value::Object(table));
        }
        doc.insert(format!("{loss}"), serde_json::Value::Object(by_part));
    }
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/tactile-latency");
    std::fs::create_dir_all(&out).expect("output directory");
    let file = out.join("online-selection.json");
    let body = serde_json::json!({"trace": path.display().to_string(), "late": LATE, "seeds": SEEDS,
        "channels": schema.names().collect::<Vec<_>>(), "losses": doc});
    std::fs::write(&file, serde_json::to_string_pretty(&body).expect("json")).expect("write");
    println!("\nwrote {}", file.display());
}
