//! Online per-channel selection from late truths, replayed on the real
//! trace and on simulated contact tasks.
//!
//! Each stream runs through each predictor as the gateway drives it: a
//! sample lost to the link (Gilbert-Elliott bursts: a burst starts with
//! probability `p`, ends with 0.3, so the mean loss is `p / (p + 0.3)`) is
//! predicted at its deadline and its true sample arrives `LATE` samples
//! later, when it corrects the history (and scores the members of the
//! selecting chain). Each predictor sees the same losses. Scored over the
//! validation and the test split (15 % each, at the end; the history before
//! each is the stream's warm-up): NRMSE per channel, the RMS error of the
//! substitutes over the channel's training-split standard deviation (a
//! channel constant there has none, and is left out of the mean). The
//! rules' settings (half-life, `WEIGHT_RATIO`, `STACK_HALF_LIFE`,
//! `STACK_RIDGE`) are fixed in the predictor crate; which rule to use is a
//! question for the validation table (`--split validation`), the test table
//! (`--split test`) reports it.
//!
//! Streams: the operator side of IoTactileSim's `sDB.txt` (`--trace`,
//! default `../shared/data/iotactilesim/sDB.txt`), the same trace for every
//! seed; or the robot side of a simulated task (`--task NAME`, `--duration-s`
//! seconds, default 25), a fresh simulator seed `100 + seed` per seed (the
//! robot bundles were trained on simulator seed 0). The seed also varies
//! the losses; the table gives mean ± std over the seeds (`--seeds`,
//! default 5).
//!
//! Predictors: each member alone (the committed FC, ResNet and LSTM bundles
//! of the stream's side; the online GP with inline refits, so the run is
//! deterministic; linear; hold) and the chain of all of them with `select =
//! "lowest-error"`, `"inverse-error"` and `"stacked"` (the default
//! half-life; the hold last, the stack's anchor).
//!
//! `cargo run --release -p tactile-benches --example online_selection -- [--trace sDB.txt | --task NAME] [--split validation|test|both] [--seeds N] [--members resnet,gp,zoh]`
//! (`--members`: a subset, as a shipped chain has);
//! the figures are also written to `target/tactile-latency/online-selection[-TASK][-MEMBERS]-SPLIT.json`.

use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tactile_predictor::{
    DEFAULT_HALF_LIFE, FallbackChain, GpConfig, LinearExtrapolation, OnlineGpPredictor,
    OnnxPredictor, Predictor, RefitMode, Selection, VarianceBound, ZeroOrderHold,
};
use tactile_signal::{Schema, Side, Split, SplitFractions, Trace, read_iotactilesim};
use tactile_sim::{SimConfig, Task, simulate};

const LATE: u64 = 5;
const END_BURST: f64 = 0.3;
/// Mean losses and the burst-start probability giving each.
const LOSSES: [f64; 2] = [0.10, 0.30];

/// The members, each alone, in chain order (the hold last); `only`, if
/// not empty, keeps those named.
fn members(schema: &Schema, only: &[String]) -> Vec<(String, Box<dyn Predictor>)> {
    let n = schema.len();
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut out: Vec<(String, Box<dyn Predictor>)> = Vec::new();
    for arch in ["resnet", "fc", "lstm"] {
        let dir = models.join(format!("{}-{arch}", schema.side));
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
    out.retain(|(name, _)| only.is_empty() || only.contains(name));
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

/// What the command line asked for.
struct Args {
    trace: PathBuf,
    task: Option<Task>,
    duration_s: f64,
    parts: Vec<&'static str>,
    seeds: u64,
    members: Vec<String>,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        trace: Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/iotactilesim/sDB.txt"),
        task: None,
        duration_s: 25.0,
        parts: vec!["validation", "test"],
        seeds: 5,
        members: Vec::new(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--trace" => args.trace = PathBuf::from(value()?),
            "--task" => {
                let name = value()?;
                args.task = Some(Task::from_name(&name).ok_or(format!("unknown task {name:?}"))?);
            }
            "--duration-s" => {
                args.duration_s = value()?
                    .parse()
                    .ok()
                    .filter(|s: &f64| s.is_finite() && *s >= 10.0 && *s <= 3600.0)
                    .ok_or("--duration-s: seconds in 10..=3600")?;
            }
            "--split" => {
                args.parts = match value()?.as_str() {
                    "validation" => vec!["validation"],
                    "test" => vec!["test"],
                    "both" => vec!["validation", "test"],
                    other => {
                        return Err(format!("--split: validation, test or both, not {other:?}"));
                    }
                }
            }
            "--seeds" => {
                args.seeds = value()?
                    .parse()
                    .ok()
                    .filter(|n| (1..=100).contains(n))
                    .ok_or("--seeds: a count in 1..=100")?;
            }
            "--members" => {
                let known = ["resnet", "fc", "lstm", "gp", "linear", "zoh"];
                args.members = value()?.split(',').map(str::to_owned).collect();
                if let Some(bad) = args.members.iter().find(|m| !known.contains(&m.as_str())) {
                    return Err(format!("--members: {bad:?} is none of {known:?}"));
                }
                if args.members.len() < 2 {
                    return Err("--members: at least two (the chain combines them)".into());
                }
            }
            other => return Err(format!("unknown argument {other:?}")),
        }
    }
    Ok(args)
}

/// Per seed, the stream and its channels' training-split standard deviations.
fn streams(args: &Args) -> Vec<(Trace, Vec<f64>)> {
    let traces: Vec<Trace> = match args.task {
        None => {
            let path = &args.trace;
            let trace =
                read_iotactilesim(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            vec![trace; args.seeds as usize]
        }
        Some(task) => (0..args.seeds)
            .map(|seed| {
                simulate(task, &SimConfig::default(), args.duration_s, 100 + seed)
                    .expect("simulate")
                    .into_pair()
                    .robot
            })
            .collect(),
    };
    traces
        .into_iter()
        .map(|trace| {
            let split =
                Split::chronological(trace.len(), SplitFractions::default()).expect("split");
            let std = (0..trace.channels())
                .map(|c| {
                    let col = &trace.column(c)[split.train.clone()];
                    let mean = col.iter().sum::<f64>() / col.len() as f64;
                    (col.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / col.len() as f64).sqrt()
                })
                .collect();
            (trace, std)
        })
        .collect()
}

fn main() {
    let args = parse_args().unwrap_or_else(|e| {
        eprintln!("online_selection: {e}");
        std::process::exit(2)
    });
    let side = if args.task.is_some() {
        Side::Robot
    } else {
        Side::Operator
    };
    let schema = Schema::paper_default(side);
    let streams = streams(&args);
    let n = schema.len();
    let names: Vec<String> = members(&schema, &args.members)
        .into_iter()
        .map(|(name, _)| name)
        .collect();
    let rules = [
        ("lowest-error", Selection::LowestError),
        ("inverse-error", Selection::InverseError),
        ("stacked", Selection::Stacked),
    ];
    let mut subjects: Vec<String> = names.clone();
    subjects.extend(rules.iter().map(|(name, _)| name.to_string()));
    let seeds = args.seeds as usize;
    let mut doc = serde_json::Map::new();
    for loss in LOSSES {
        // nrmse[part][subject][seed][channel]
        let mut nrmse = vec![vec![vec![vec![0.0; n]; seeds]; subjects.len()]; args.parts.len()];
        for (seed, (trace, std)) in streams.iter().enumerate() {
            let split =
                Split::chronological(trace.len(), SplitFractions::default()).expect("split");
            let ranges: Vec<_> = args
                .parts
                .iter()
                .map(|&part| match part {
                    "validation" => split.validation.clone(),
                    _ => split.test.clone(),
                })
                .collect();
            for (s, subject) in subjects.iter().enumerate() {
                let mut p: Box<dyn Predictor> = match rules.iter().find(|(name, _)| name == subject)
                {
                    Some(&(_, rule)) => {
                        let all = members(&schema, &args.members)
                            .into_iter()
                            .map(|(_, p)| p)
                            .collect();
                        Box::new(
                            FallbackChain::new(all, VarianceBound::Scalar(f64::MAX))
                                .and_then(|c| c.with_selection(rule, DEFAULT_HALF_LIFE))
                                .expect("chain"),
                        )
                    }
                    None => {
                        members(&schema, &args.members)
                            .into_iter()
                            .find(|(name, _)| name == subject)
                            .expect("member")
                            .1
                    }
                };
                let sums = replay(p.as_mut(), trace, &ranges, loss, seed as u64);
                for (part, (sq, count)) in sums.iter().enumerate() {
                    for c in 0..n {
                        nrmse[part][s][seed][c] = if std[c] > 0.0 {
                            (sq[c] / (*count).max(1) as f64).sqrt() / std[c]
                        } else {
                            f64::NAN
                        };
                    }
                }
            }
        }
        let mut by_part = serde_json::Map::new();
        for (part, part_name) in args.parts.iter().enumerate() {
            println!(
                "\nloss {:.0} % (bursts), truths {LATE} samples late, {seeds} seeds; NRMSE on the {part_name} split",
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
                // Over the channels that vary (a simulated task moves along some axes only).
                let varying = |row: &[f64]| {
                    let kept: Vec<f64> = row.iter().copied().filter(|x| x.is_finite()).collect();
                    kept.iter().sum::<f64>() / kept.len().max(1) as f64
                };
                let (m, sd) = stat(&varying);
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
    let stream = match args.task {
        Some(task) => format!("-{}", task.folder()),
        None => String::new(),
    };
    let subset = if args.members.is_empty() {
        String::new()
    } else {
        format!("-{}", args.members.join("+"))
    };
    let file = out.join(format!(
        "online-selection{stream}{subset}-{}.json",
        args.parts.join("-")
    ));
    let source = match args.task {
        Some(task) => format!(
            "simulated {task}, robot side, {} s, simulator seeds 100..",
            args.duration_s
        ),
        None => args.trace.display().to_string(),
    };
    let body = serde_json::json!({"stream": source, "late": LATE, "seeds": args.seeds, "members": names,
        "channels": schema.names().collect::<Vec<_>>(), "losses": doc});
    std::fs::write(&file, serde_json::to_string_pretty(&body).expect("json")).expect("write");
    println!("\nwrote {}", file.display());
}
