//! The fallback chain's gate and the gateway's predictor specification.

use proptest::prelude::*;
use tactile_predictor::{
    BuildError, FallbackChain, GpTarget, LinearExtrapolation, OutputRejections, PredictError,
    Predictor, PredictorSpec, Selection, VarianceBound, WEIGHT_RATIO, ZeroOrderHold, build,
};
use tactile_signal::{PredictorId, Schema, Side};

fn chain(bound: VarianceBound) -> FallbackChain {
    FallbackChain::new(
        vec![
            Box::new(LinearExtrapolation::new(2, 8).unwrap()),
            Box::new(ZeroOrderHold::new(2, 8).unwrap()),
        ],
        bound,
    )
    .unwrap()
}

#[test]
fn the_gate_falls_through_when_the_variance_exceeds_the_bound() {
    // Channel 0 is a line (zero second differences), channel 1 jumps about.
    let rows = [[0.0, 0.0], [1.0, 4.0], [2.0, 0.0], [3.0, 4.0], [4.0, 0.0]];
    let (mut m, mut v) = ([0.0; 2], [0.0; 2]);

    let mut loose = chain(VarianceBound::Scalar(1e6));
    let mut tight = chain(VarianceBound::PerChannel(vec![1e6, 1.0]));
    for p in [&mut loose, &mut tight] {
        for (seq, row) in rows.iter().enumerate() {
            p.observe(seq as u64, row).unwrap();
        }
    }
    loose.predict_next(5, &mut m, &mut v).unwrap();
    assert_eq!(loose.last_source(), PredictorId::Linear);
    assert_eq!(m, [5.0, -4.0]);
    assert!(loose.last_ratio() <= 1.0);

    // Linear's variance on channel 1 (mean squared second difference 64)
    // and the hold's (16) both exceed 1: the last member is the last resort.
    tight.predict_next(5, &mut m, &mut v).unwrap();
    assert_eq!(tight.last_source(), PredictorId::Zoh);
    assert_eq!(tight.id(), PredictorId::Zoh);
    assert_eq!(m, [4.0, 0.0]);
    assert!(tight.last_ratio() > 1.0);
}

#[test]
fn members_that_cannot_predict_yet_are_skipped() {
    let mut c = chain(VarianceBound::Scalar(1.0));
    c.observe(0, &[1.0, 2.0]).unwrap();
    let (mut m, mut v) = ([0.0; 2], [0.0; 2]);
    // Linear needs two samples; the hold carries on.
    c.predict_next(1, &mut m, &mut v).unwrap();
    assert_eq!(c.last_source(), PredictorId::Zoh);
    assert_eq!(m, [1.0, 2.0]);
    // The linear member restarts with the next real sample and catches up.
    for seq in 2..6 {
        c.observe(seq, &[seq as f64, 2.0]).unwrap();
    }
    c.predict_next(6, &mut m, &mut v).unwrap();
    assert_eq!(c.last_source(), PredictorId::Linear);
    assert_eq!(m, [6.0, 2.0]);
    c.correct(6, &[6.0, 2.0]).unwrap();
    assert!(matches!(
        c.correct(6, &[6.0, 2.0]),
        Err(PredictError::NotProvisional { seq: 6 })
    ));
}

#[test]
fn a_member_whose_prediction_is_not_finite_falls_through_and_is_counted() {
    // Finite samples whose extrapolation overflows: 2·x₁ − x₀ = 3e308 = inf.
    let mut c = chain(VarianceBound::Scalar(1e300));
    c.observe(0, &[-1e308, 0.0]).unwrap();
    c.observe(1, &[1e308, 0.0]).unwrap();
    let (mut m, mut v) = ([0.0; 2], [0.0; 2]);
    c.predict_next(2, &mut m, &mut v).unwrap();
    assert_eq!(c.last_source(), PredictorId::Zoh);
    assert_eq!(m, [1e308, 0.0]);
    // The hold's own residual overflowed too: its variance is "unknown"
    // (infinite), which is not a fault and never passes a gate.
    assert!(v.iter().all(|v| !v.is_nan() && *v >= 0.0));
    assert_eq!(
        c.output_rejections(),
        OutputRejections {
            non_finite_mean: 1,
            non_finite_variance: 0
        }
    );
    // The refused member restarts from the next real sample.
    for seq in 3..6 {
        c.observe(seq, &[seq as f64, 0.0]).unwrap();
    }
    c.predict_next(6, &mut m, &mut v).unwrap();
    assert_eq!(c.last_source(), PredictorId::Linear);
    assert_eq!(m, [6.0, 0.0]);

    // A chain whose every member overflows refuses the prediction.
    let mut alone = FallbackChain::new(
        vec![Box::new(LinearExtrapolation::new(2, 8).unwrap())],
        VarianceBound::Scalar(1.0),
    )
    .unwrap();
    alone.observe(0, &[-1e308, 0.0]).unwrap();
    alone.observe(1, &[1e308, 0.0]).unwrap();
    assert!(matches!(
        alone.predict_next(2, &mut m, &mut v),
        Err(PredictError::NonFiniteOutput {
            output: "mean",
            channel: 0,
            ..
        })
    ));
    // Nothing of the refused prediction stays: the stream goes on at 2.
    alone.observe(2, &[1.0, 0.0]).unwrap();
}

#[test]
fn chain_construction_checks_its_arguments() {
    let err = FallbackChain::new(vec![], VarianceBound::Scalar(1.0)).unwrap_err();
    assert!(matches!(err, BuildError::Config { ref field, .. } if field == "members"));
    let mixed: Vec<Box<dyn Predictor>> = vec![
        Box::new(ZeroOrderHold::new(2, 8).unwrap()),
        Box::new(ZeroOrderHold::new(3, 8).unwrap()),
    ];
    let err = FallbackChain::new(mixed, VarianceBound::Scalar(1.0)).unwrap_err();
    assert!(matches!(err, BuildError::Config { ref field, .. } if field == "members[1]"));
    let two: Vec<Box<dyn Predictor>> = vec![Box::new(ZeroOrderHold::new(2, 8).unwrap())];
    let err = FallbackChain::new(two, VarianceBound::PerChannel(vec![1.0, -1.0])).unwrap_err();
    assert!(matches!(err, BuildError::Config { ref field, .. } if field == "variance-bound[1]"));
}

fn parse(text: &str) -> Result<PredictorSpec, toml::de::Error> {
    toml::from_str(text)
}

#[test]
fn specs_parse_from_kebab_case_toml() {
    let spec = parse(
        r#"
        kind = "chain"
        variance-bound = [1.0, 2.0, 3.0]
        members = [
            { kind = "gp", window = 50, refit-every = 5, refit = "inline", input-channels = ["p_x", "operator.f_x"] },
            { kind = "linear", residual-window = 4 },
            { kind = "zoh" },
        ]
        "#,
    )
    .unwrap();
    let schema = Schema::one_dof(Side::Operator);
    let p = build(&spec, &schema).unwrap();
    assert_eq!(p.channels(), 3);
    assert_eq!(p.id(), PredictorId::Gp);
}

#[test]
fn unknown_fields_and_kinds_are_rejected_by_name() {
    let err = parse("kind = \"zoh\"\nresidual-windw = 3").unwrap_err();
    assert!(err.to_string().contains("residual-windw"), "{err}");
    let err = parse("kind = \"gp\"\nwindw = 3").unwrap_err();
    assert!(err.to_string().contains("windw"), "{err}");
    let err = parse("kind = \"kalman\"").unwrap_err();
    assert!(err.to_string().contains("kalman"), "{err}");
    let err = parse("kind = \"gp\"\ntarget = \"levels\"").unwrap_err();
    assert!(err.to_string().contains("levels"), "{err}");
    for (text, target) in [
        ("increment", GpTarget::Increment),
        ("level", GpTarget::Level),
    ] {
        let spec = parse(&format!("kind = \"gp\"\ntarget = \"{text}\"")).unwrap();
        assert!(
            matches!(spec, PredictorSpec::Gp(ref g) if g.target == target),
            "{spec:?}"
        );
    }
}

#[test]
fn build_errors_name_the_field() {
    let schema = Schema::one_dof(Side::Robot);
    let field_of = |text: &str| match build(&parse(text).unwrap(), &schema) {
        Err(BuildError::Config { field, .. }) | Err(BuildError::BundleAt { field, .. }) => field,
        Err(other) => panic!("expected a configuration error, got {other}"),
        Ok(_) => panic!("expected a configuration error, got a predictor"),
    };
    assert_eq!(
        field_of("kind = \"chain\"\nvariance-bound = [1.0]\nmembers = [{ kind = \"zoh\" }]"),
        "variance-bound"
    );
    assert_eq!(
        field_of(
            "kind = \"chain\"\nvariance-bound = 1.0\nmembers = [{ kind = \"zoh\" }, { kind = \"gp\", input-channels = [\"p_x\", \"q_z\"] }]"
        ),
        "members[1].input-channels[1]"
    );
    assert_eq!(
        field_of(
            "kind = \"chain\"\nvariance-bound = 1.0\nmembers = [{ kind = \"onnx\", bundle = \"/nonexistent/bundle\" }]"
        ),
        "members[0].bundle"
    );
    assert_eq!(field_of("kind = \"gp\"\nlags = 0"), "lags");
}

#[test]
fn a_member_short_of_history_is_kept_in_step_by_the_chosen_prediction() {
    // Every other sample is missing from the start. The line needs two
    // samples; it first fails, is fed the hold's prediction for the missing
    // sample, and from then on predicts: it does not restart (and fail
    // again) at every real sample.
    let mut p = chain(VarianceBound::Scalar(1e6));
    let (mut m, mut v) = ([0.0; 2], [0.0; 2]);
    let mut sources = Vec::new();
    for seq in 0..12u64 {
        let row = [seq as f64, 1.0];
        if seq % 2 == 0 {
            p.observe(seq, &row).unwrap();
        } else {
            p.predict_next(seq, &mut m, &mut v).unwrap();
            sources.push(p.last_source());
            // The late truth reaches the members that predicted it.
            p.correct(seq, &row).unwrap();
        }
    }
    assert_eq!(sources[0], PredictorId::Zoh);
    assert!(
        sources[2..].iter().all(|&s| s == PredictorId::Linear),
        "{sources:?}"
    );
}

/// One call of a stream: a real sample, a missed one, or the late truth of
/// the `back`-th newest predicted sample.
#[derive(Debug, Clone)]
enum Call {
    Observe(f64),
    Predict,
    Correct { back: usize, value: f64 },
}

fn call() -> impl Strategy<Value = Call> {
    prop_oneof![
        (-10.0f64..10.0).prop_map(Call::Observe),
        Just(Call::Predict),
        (0usize..4, -10.0f64..10.0).prop_map(|(back, value)| Call::Correct { back, value }),
    ]
}

/// The chain's members standing alone, and `c` and them fed the same two
/// first samples; returns them and the next sequence.
fn started(c: &mut FallbackChain) -> (Vec<Box<dyn Predictor>>, u64) {
    let mut alone: Vec<Box<dyn Predictor>> = vec![
        Box::new(LinearExtrapolation::new(2, 8).unwrap()),
        Box::new(ZeroOrderHold::new(2, 8).unwrap()),
    ];
    for (seq, first) in [[0.0, 1.0], [0.5, -1.0]].iter().enumerate() {
        c.observe(seq as u64, first).unwrap();
        alone
            .iter_mut()
            .for_each(|p| p.observe(seq as u64, first).unwrap());
    }
    (alone, 2)
}

proptest! {
    /// Members that can always predict see the stream as they would alone,
    /// and the chain returns the first whose variance passes the gate (the
    /// last when none does).
    #[test]
    fn the_chain_predicts_what_its_first_passing_member_would_alone(
        calls in proptest::collection::vec(call(), 1..40), bound in 0.01f64..10.0,
    ) {
        let mut c = chain(VarianceBound::Scalar(bound));
        let (mut alone, mut seq) = started(&mut c);
        let mut predicted = Vec::new();
        let (mut m, mut v) = ([0.0; 2], [0.0; 2]);
        for call in calls {
            match call {
                Call::Observe(x) => {
                    c.observe(seq, &[x, -x]).unwrap();
                    alone.iter_mut().for_each(|p| p.observe(seq, &[x, -x]).unwrap());
                    seq += 1;
                }
                Call::Predict => {
                    c.predict_next(seq, &mut m, &mut v).unwrap();
                    let mut expected: Option<(usize, [f64; 2], bool)> = None;
                    for (i, p) in alone.iter_mut().enumerate() {
                        let (mut pm, mut pv) = ([0.0; 2], [0.0; 2]);
                        p.predict_next(seq, &mut pm, &mut pv).unwrap();
                        let passes = pv.iter().all(|&var| var / bound <= 1.0);
                        if expected.is_none_or(|(_, _, passed)| !passed) {
                            expected = Some((i, pm, passes));
                        }
                    }
                    let (i, pm, _) = expected.unwrap();
                    prop_assert_eq!(c.last_source_index(), i);
                    prop_assert_eq!(m, pm);
                    predicted.push(seq);
                    seq += 1;
                }
                Call::Correct { back, value } => {
                    let Some(&late) = predicted.iter().rev().nth(back) else {
                        continue;
                    };
                    predicted.retain(|&s| s != late);
                    c.correct(late, &[value, value]).unwrap();
                    alone.iter_mut().for_each(|p| p.correct(late, &[value, value]).unwrap());
                }
            }
        }
    }
}

const HALF_LIFE: f64 = 3.0;

fn selecting(bound: VarianceBound) -> FallbackChain {
    chain(bound)
        .with_selection(Selection::LowestError, HALF_LIFE)
        .unwrap()
}

proptest! {
    /// `select = "lowest-error"`: each channel's published value is the
    /// prediction of the member a reference scoring picks (the lowest
    /// exponentially weighted squared error against the late truths among
    /// the members that pass the gate on that channel, unscored last, ties
    /// to the earlier; the last member when none passes), and every member
    /// sees the stream as it would alone.
    #[test]
    fn lowest_error_publishes_per_channel_the_member_a_reference_score_picks(
        calls in proptest::collection::vec(call(), 1..60), bound in 0.01f64..10.0,
    ) {
        let mut c = selecting(VarianceBound::Scalar(bound));
        let (mut alone, mut seq) = started(&mut c);
        let alpha = 1.0 - 0.5_f64.powf(1.0 / HALF_LIFE);
        let mut error = [[f64::NAN; 2]; 2];
        let mut pending: std::collections::HashMap<u64, Vec<[f64; 2]>> = Default::default();
        let mut predicted = Vec::new();
        let (mut m, mut v) = ([0.0; 2], [0.0; 2]);
        for call in calls {
            match call {
                Call::Observe(x) => {
                    c.observe(seq, &[x, -x]).unwrap();
                    alone.iter_mut().for_each(|p| p.observe(seq, &[x, -x]).unwrap());
                    seq += 1;
                }
                Call::Predict => {
                    c.predict_next(seq, &mut m, &mut v).unwrap();
                    let mut means = Vec::new();
                    let mut passes = Vec::new();
                    for p in alone.iter_mut() {
                        let (mut pm, mut pv) = ([0.0; 2], [0.0; 2]);
                        p.predict_next(seq, &mut pm, &mut pv).unwrap();
                        means.push(pm);
                        passes.push(pv.map(|var| var / bound <= 1.0));
                    }
                    for ch in 0..2 {
                        let rank = |i: usize| if error[i][ch].is_nan() { f64::INFINITY } else { error[i][ch] };
                        let mut best: Option<usize> = None;
                        for i in (0..2).filter(|&i| passes[i][ch]) {
                            if best.is_none_or(|b| rank(i) < rank(b)) {
                                best = Some(i);
                            }
                        }
                        let chosen = best.unwrap_or(1);
                        prop_assert_eq!(m[ch], means[chosen][ch]);
                        prop_assert_eq!(c.channel_sources()[ch], chosen);
                    }
                    pending.insert(seq, means);
                    predicted.push(seq);
                    seq += 1;
                }
                Call::Correct { back, value } => {
                    let Some(&late) = predicted.iter().rev().nth(back) else {
                        continue;
                    };
                    predicted.retain(|&s| s != late);
                    c.correct(late, &[value, value]).unwrap();
                    alone.iter_mut().for_each(|p| p.correct(late, &[value, value]).unwrap());
                    if let Some(means) = pending.remove(&late) {
                        for (i, pm) in means.iter().enumerate() {
                            for ch in 0..2 {
                                let e = (pm[ch] - value).powi(2);
                                let old = error[i][ch];
                                error[i][ch] = if old.is_nan() { e } else { old + alpha * (e - old) };
                                prop_assert_eq!(c.online_error(i, ch).unwrap().0, error[i][ch]);
                            }
                        }
                    }
                }
            }
        }
    }
}

proptest! {
    /// `select = "inverse-error"`: each channel's published mean is the
    /// weighted mean of the gated members within `WEIGHT_RATIO` of the
    /// lowest error, weights `1 / E`, and its variance the mixture's; with
    /// no member scored, the `lowest-error` rule (chain order).
    #[test]
    fn inverse_error_publishes_the_weighted_mean_of_the_members_near_the_best(
        calls in proptest::collection::vec(call(), 1..60), bound in 0.01f64..10.0,
    ) {
        let mut c = chain(VarianceBound::Scalar(bound))
            .with_selection(Selection::InverseError, HALF_LIFE)
            .unwrap();
        let (mut alone, mut seq) = started(&mut c);
        let mut predicted = Vec::new();
        let (mut m, mut v) = ([0.0; 2], [0.0; 2]);
        for call in calls {
            match call {
                Call::Observe(x) => {
                    c.observe(seq, &[x, -x]).unwrap();
                    alone.iter_mut().for_each(|p| p.observe(seq, &[x, -x]).unwrap());
                    seq += 1;
                }
                Call::Predict => {
                    c.predict_next(seq, &mut m, &mut v).unwrap();
                    let mut out = Vec::new();
                    for p in alone.iter_mut() {
                        let (mut pm, mut pv) = ([0.0; 2], [0.0; 2]);
                        p.predict_next(seq, &mut pm, &mut pv).unwrap();
                        out.push((pm, pv));
                    }
                    for ch in 0..2 {
                        let gated: Vec<usize> = (0..2).filter(|&i| out[i].1[ch] / bound <= 1.0).collect();
                        let error = |i: usize| c.online_error(i, ch).unwrap().0;
                        let best = gated.iter().map(|&i| error(i)).filter(|e| e.is_finite()).min_by(f64::total_cmp);
                        let weights: Vec<(usize, f64)> = match best {
                            None => {
                                // Unscored: the first gated member, else the last.
                                vec![(gated.first().copied().unwrap_or(1), 1.0)]
                            }
                            Some(b) => {
                                let w: Vec<(usize, f64)> = gated.iter()
                                    .filter(|&&i| error(i) <= WEIGHT_RATIO * b)
                                    .map(|&i| (i, if b == 0.0 { f64::from(error(i) == 0.0) } else { b / error(i) }))
                                    .filter(|&(_, w)| w > 0.0)
                                    .collect();
                                let total: f64 = w.iter().map(|(_, w)| w).sum();
                                w.into_iter().map(|(i, w)| (i, w / total)).collect()
                            }
                        };
                        let mu: f64 = weights.iter().map(|&(i, w)| w * out[i].0[ch]).sum();
                        let var: f64 = weights.iter().map(|&(i, w)| w * (out[i].1[ch] + (out[i].0[ch] - mu).powi(2))).sum();
                        prop_assert!((m[ch] - mu).abs() <= 1e-12 * (1.0 + mu.abs()), "{} vs {}", m[ch], mu);
                        prop_assert!((v[ch] - var).abs() <= 1e-12 * (1.0 + var.abs()), "{} vs {}", v[ch], var);
                    }
                    predicted.push(seq);
                    seq += 1;
                }
                Call::Correct { back, value } => {
                    let Some(&late) = predicted.iter().rev().nth(back) else {
                        continue;
                    };
                    predicted.retain(|&s| s != late);
                    c.correct(late, &[value, value]).unwrap();
                    alone.iter_mut().for_each(|p| p.correct(late, &[value, value]).unwrap());
                }
            }
        }
    }
}

#[test]
fn lowest_error_beats_every_member_when_each_is_best_on_a_channel() {
    // Channel 0 is a ramp (the line is exact, the hold lags by the slope);
    // channel 1 alternates +-1 (the hold errs by 2, the line by 4).
    let row = |k: u64| [2.0 * k as f64, if k.is_multiple_of(2) { 1.0 } else { -1.0 }];
    let run = |p: &mut dyn Predictor| {
        let mut sq = [0.0; 2];
        let mut late: Vec<u64> = Vec::new();
        let (mut m, mut v) = ([0.0; 2], [0.0; 2]);
        for k in 0..3000u64 {
            // Each missed sample's truth arrives three samples late.
            while late.first().is_some_and(|&s| s + 3 <= k) {
                let s = late.remove(0);
                p.correct(s, &row(s)).unwrap();
            }
            if k >= 10 && k % 4 == 1 {
                p.predict_next(k, &mut m, &mut v).unwrap();
                for c in 0..2 {
                    sq[c] += (m[c] - row(k)[c]).powi(2);
                }
                late.push(k);
            } else {
                p.observe(k, &row(k)).unwrap();
            }
        }
        sq
    };
    let mut linear = LinearExtrapolation::new(2, 8).unwrap();
    let mut zoh = ZeroOrderHold::new(2, 8).unwrap();
    let mut first = chain(VarianceBound::Scalar(f64::MAX));
    let mut select = selecting(VarianceBound::Scalar(f64::MAX));
    let (l, z, f, s) = (
        run(&mut linear),
        run(&mut zoh),
        run(&mut first),
        run(&mut select),
    );
    assert_eq!(f, l, "select = first with no gate is the first member");
    assert_eq!(select.channel_sources(), [0, 1]);
    for c in 0..2 {
        assert!(
            s[c] <= l[c].min(z[c]) * 1.01,
            "channel {c}: {s:?} vs {l:?} / {z:?}"
        );
    }
    let total = |e: [f64; 2]| e[0] + e[1];
    assert!(total(s) < 0.9 * total(l).min(total(z)), "{s:?} {l:?} {z:?}");
}

#[test]
fn the_selection_and_its_half_life_parse_and_are_checked_by_name() {
    let spec = parse("kind = \"chain\"\nselect = \"lowest-error\"\nhalf-life = 50\nmembers = [{ kind = \"linear\" }, { kind = \"zoh\" }]")
        .unwrap();
    let schema = Schema::one_dof(Side::Operator);
    build(&spec, &schema).unwrap();
    let bad = parse("kind = \"chain\"\nselect = \"lowest-error\"\nhalf-life = 0.5\nmembers = [{ kind = \"zoh\" }]").unwrap();
    match build(&bad, &schema).map(drop) {
        Err(BuildError::Config { field, .. }) => assert_eq!(field, "half-life"),
        other => panic!("expected half-life named, got {other:?}"),
    }
    for worst in ["nan", "inf", "-inf", "0", "-1"] {
        let bad = parse(&format!("kind = \"chain\"\nselect = \"inverse-error\"\nhalf-life = {worst}\nmembers = [{{ kind = \"zoh\" }}]"))
            .unwrap();
        assert!(
            matches!(build(&bad, &schema).map(drop), Err(BuildError::Config { ref field, .. }) if field == "half-life"),
            "half-life = {worst} must be refused by name"
        );
    }
    let weighted = parse("kind = \"chain\"\nselect = \"inverse-error\"\nmembers = [{ kind = \"linear\" }, { kind = \"zoh\" }]")
        .unwrap();
    build(&weighted, &schema).unwrap();
    assert!(parse("kind = \"chain\"\nselect = \"best\"\nmembers = [{ kind = \"zoh\" }]").is_err());
}
