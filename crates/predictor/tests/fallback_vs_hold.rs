//! The online GP as the gateway uses it, against the hold it replaces.
//!
//! A stream with bursty loss (Gilbert-Elliott: a burst starts with
//! probability 2 %, ends with 30 %): each lost sample is predicted at its
//! deadline (the prediction enters the history as provisional) and
//! corrected when its late truth arrives `LATE` samples later. The score
//! per channel is the RMS error of the substitutes and of the zero-order
//! hold over the last real sample, in units of the channel's standard
//! deviation. `cargo test -p tactile-predictor --test fallback_vs_hold --
//! --nocapture` prints the table.

use std::collections::VecDeque;
use std::path::Path;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tactile_predictor::{
    DEFAULT_HALF_LIFE, DEFAULT_RESIDUAL_WINDOW, FallbackChain, GpConfig, GpTarget,
    OnlineGpPredictor, Predictor, RefitMode, Selection, VarianceBound, ZeroOrderHold,
};
use tactile_signal::{Side, Trace};

const LATE: u64 = 5;

#[derive(Debug)]
struct Score {
    substitutes: usize,
    /// RMS error / std per channel: (GP, hold).
    rms: Vec<(f64, f64)>,
    /// Largest single |error| / std: (GP, hold).
    worst: (f64, f64),
}

impl Score {
    fn mean(&self) -> (f64, f64) {
        let n = self.rms.len() as f64;
        let gp = self.rms.iter().map(|r| r.0).sum::<f64>() / n;
        let hold = self.rms.iter().map(|r| r.1).sum::<f64>() / n;
        (gp, hold)
    }
}

fn score(t: &Trace, predictor: &mut dyn Predictor) -> Score {
    let n = t.channels();
    let std: Vec<f64> = (0..n)
        .map(|c| {
            let col = t.column(c);
            let m = col.iter().sum::<f64>() / col.len() as f64;
            let var = col.iter().map(|x| (x - m).powi(2)).sum::<f64>() / col.len() as f64;
            var.sqrt().max(1e-12)
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut in_burst = false;
    let mut late: VecDeque<u64> = VecDeque::new();
    let mut last_real = t.row(0).to_vec();
    let (mut sq, mut worst, mut substitutes) = (vec![(0.0, 0.0); n], (0.0_f64, 0.0_f64), 0);
    let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
    for k in 0..t.len() as u64 {
        while late.front().is_some_and(|&s| s + LATE <= k) {
            let s = late.pop_front().expect("a late sample");
            predictor.correct(s, t.row(s as usize)).expect("correct");
        }
        in_burst = if in_burst {
            !rng.random_bool(0.3)
        } else {
            rng.random_bool(0.02)
        };
        let row = t.row(k as usize);
        let lost = in_burst && k >= 300;
        if lost {
            predictor.prepare().expect("prepare");
            predictor.predict_next(k, &mut m, &mut v).expect("predict");
            assert!(m.iter().chain(&v).all(|x| x.is_finite()));
            late.push_back(k);
            substitutes += 1;
            for c in 0..n {
                let e = ((m[c] - row[c]) / std[c], (last_real[c] - row[c]) / std[c]);
                sq[c].0 += e.0 * e.0;
                sq[c].1 += e.1 * e.1;
                worst = (worst.0.max(e.0.abs()), worst.1.max(e.1.abs()));
            }
        } else {
            predictor.observe(k, row).expect("observe");
            last_real.copy_from_slice(row);
        }
    }
    let rms = sq
        .iter()
        .map(|(p, h)| {
            let k = substitutes as f64;
            ((p / k).sqrt(), (h / k).sqrt())
        })
        .collect();
    Score {
        substitutes,
        rms,
        worst,
    }
}

/// The gateway's shipped GP member (`edge.toml`), refitting inline so the
/// run is deterministic.
fn gateway_gp(channels: usize, target: GpTarget) -> OnlineGpPredictor {
    let config = GpConfig {
        window: 100,
        lags: 10,
        refit_every: 5000,
        refit: RefitMode::Inline,
        target,
        ..GpConfig::default()
    };
    OnlineGpPredictor::new(channels, config).expect("GP")
}

/// The GP and the hold under `select = "lowest-error"` (`edge.toml`'s
/// default half-life, no variance gate): per channel, whichever has the
/// lower recent error against the late truths.
fn gp_or_hold(channels: usize) -> FallbackChain {
    let members: Vec<Box<dyn Predictor>> = vec![
        Box::new(gateway_gp(channels, GpTarget::Increment)),
        Box::new(ZeroOrderHold::new(channels, DEFAULT_RESIDUAL_WINDOW).expect("hold")),
    ];
    FallbackChain::new(members, VarianceBound::Scalar(f64::MAX))
        .and_then(|c| c.with_selection(Selection::LowestError, DEFAULT_HALF_LIFE))
        .expect("chain")
}

fn report(what: &str, t: &Trace, s: &Score) {
    println!("{what}: {} substitutes", s.substitutes);
    for (c, (p, h)) in t.schema.channels.iter().zip(&s.rms) {
        println!("{:>8}: GP {p:.4}  hold {h:.4}", c.name);
    }
    let (p, h) = s.mean();
    println!(
        "    mean: GP {p:.4}  hold {h:.4}; worst GP {:.2} hold {:.2}",
        s.worst.0, s.worst.1
    );
}

fn contact_stream() -> Trace {
    let config = tactile_sim::SimConfig::default();
    tactile_sim::simulate(tactile_sim::Task::DragMaxStiffnessY, &config, 12.0, 7)
        .expect("simulation")
        .into_pair()
        .side(Side::Robot)
        .clone()
}

#[test]
fn the_gp_fallback_stays_near_the_hold_on_a_stream_with_contact_events() {
    // Within a burst the GP extrapolates the increments it predicted itself;
    // where contact changes velocity and force abruptly that costs a few per
    // cent against the hold (the online choice between members is what
    // closes the gap), but it never runs away from the hold.
    let t = contact_stream();
    let s = score(&t, &mut gateway_gp(t.channels(), GpTarget::Increment));
    report("robot side, drag against the wall (simulated)", &t, &s);
    let (gp, hold) = s.mean();
    assert!(s.substitutes > 300, "{} substitutes", s.substitutes);
    assert!(gp <= 1.15 * hold, "GP {gp} vs hold {hold}");
    assert!(s.worst.0 <= 1.2 * s.worst.1, "worst {:?}", s.worst);
}

#[test]
fn the_gp_chosen_per_channel_against_the_hold_is_no_worse_than_the_hold_on_contact() {
    // Scored against the late truths, the hold takes the channels where
    // contact makes the GP's own extrapolation worse than holding.
    let t = contact_stream();
    let s = score(&t, &mut gp_or_hold(t.channels()));
    report("robot side, GP or hold per channel (lowest-error)", &t, &s);
    let (chosen, hold) = s.mean();
    assert!(s.substitutes > 300, "{} substitutes", s.substitutes);
    assert!(chosen <= 1.02 * hold, "chosen {chosen} vs hold {hold}");
}

#[test]
fn the_papers_level_target_reverts_to_the_window_mean_far_from_its_data() {
    // The paper's formulation as the fallback: after a contact event the
    // posterior mean falls back to the level before it, many standard
    // deviations from the hold. This is why the gateway regresses increments.
    let t = contact_stream();
    let s = score(&t, &mut gateway_gp(t.channels(), GpTarget::Level));
    report("robot side, level targets", &t, &s);
    let (gp, hold) = s.mean();
    assert!(gp > 2.0 * hold, "GP {gp} vs hold {hold}");
}

#[test]
fn the_gp_fallback_beats_the_hold_on_the_real_operator_trace() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/iotactilesim/sDB.txt");
    if !path.exists() {
        assert!(
            std::env::var_os("CI").is_none(),
            "{} is missing (required under CI)",
            path.display()
        );
        eprintln!("skipping: {} is missing", path.display());
        return;
    }
    let t = tactile_signal::read_iotactilesim(&path).expect("real trace");
    let s = score(&t, &mut gateway_gp(t.channels(), GpTarget::Increment));
    report("operator, real trace", &t, &s);
    let (gp, hold) = s.mean();
    assert!(gp < hold, "GP {gp} vs hold {hold}");
    let better = s.rms.iter().filter(|(p, h)| p < h).count();
    assert!(2 * better > s.rms.len(), "better on {better} channels");
}
