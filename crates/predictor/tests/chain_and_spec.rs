//! The fallback chain's gate and the gateway's predictor specification.

use proptest::prelude::*;
use tactile_predictor::{
    BuildError, FallbackChain, GpTarget, LinearExtrapolation, OutputRejections, PredictError,
    Predictor, PredictorSpec, VarianceBound, ZeroOrderHold, build,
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

proptest! {
    /// Members that can always predict see the stream as they would alone,
    /// and the chain returns the first whose variance passes the gate (the
    /// last when none does).
    #[test]
    fn the_chain_predicts_what_its_first_passing_member_would_alone(
        calls in proptest::collection::vec(call(), 1..40), bound in 0.01f64..10.0,
    ) {
        let mut c = chain(VarianceBound::Scalar(bound));
        let mut alone: Vec<Box<dyn Predictor>> = vec![
            Box::new(LinearExtrapolation::new(2, 8).unwrap()),
            Box::new(ZeroOrderHold::new(2, 8).unwrap()),
        ];
        let mut predicted = Vec::new();
        let mut seq = 0u64;
        for first in [[0.0, 1.0], [0.5, -1.0]] {
            c.observe(seq, &first).unwrap();
            alone.iter_mut().for_each(|p| p.observe(seq, &first).unwrap());
            seq += 1;
        }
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
