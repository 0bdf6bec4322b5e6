//! The committed model bundles (`models/<side>-<arch>/`, produced by the py
//! pipeline) through the loader and the predictor, and bad bundles made
//! from them.

mod support;

use std::path::{Path, PathBuf};

use serde_json::Value;
use tactile_predictor::{
    Architecture, Bundle, BundleError, Engine, Golden, OnnxPredictor, Predictor, PredictorSpec,
};
use tactile_signal::{PredictorId, Schema, Side};

use support::bundle_dir;

fn golden(dir: &Path) -> Golden {
    serde_json::from_slice(&std::fs::read(dir.join("golden.json")).unwrap()).unwrap()
}

/// A full schema row whose input columns hold `input` (other columns arbitrary).
fn full_row(bundle: &Bundle, channels: usize, input: &[f64], filler: f64) -> Vec<f64> {
    let mut row = vec![filler; channels];
    for (&c, &v) in bundle.input_columns().iter().zip(input) {
        row[c] = v;
    }
    row
}

fn assert_matches_golden(
    bundle: &Bundle,
    tolerance: f64,
    expected_mean: &[Vec<f64>],
    expected_var: &[Vec<f64>],
    mean: &[f64],
    var: &[f64],
    steps: usize,
) {
    let n = bundle.output_columns().len();
    for step in 0..steps {
        for (j, &c) in bundle.output_columns().iter().enumerate() {
            for (what, want, got) in [
                ("mean", expected_mean[step][j], mean[step * n + c]),
                ("variance", expected_var[step][j], var[step * n + c]),
            ] {
                assert!(
                    (got - want).abs() <= tolerance * want.abs().max(1.0),
                    "{what}[{step}][{j}]: {got} vs golden {want}"
                );
            }
        }
    }
}

fn check_side(side: Side) {
    let schema = Schema::paper_default(side);
    for arch in ["fc", "resnet", "lstm"] {
        let Some(dir) = bundle_dir(side, arch) else {
            continue;
        };
        let bundle = Bundle::load(&dir, &schema).unwrap();
        // Every shipped network runs on the static plan by default.
        assert_eq!(
            bundle.engine(),
            Engine::StaticPlan,
            "{arch}: {:?}",
            bundle.static_plan_refusal()
        );
        for engine in [Engine::StaticPlan, Engine::Tract] {
            check_bundle(&bundle, &dir, &schema, engine, arch);
        }
    }
}

/// The golden cases through the predictor on `engine`: observed, forecast,
/// predicted step by step, and with a late correction.
fn check_bundle(bundle: &Bundle, dir: &Path, schema: &Schema, engine: Engine, arch: &str) {
    let side = schema.side;
    let m = bundle.metadata();
    assert_eq!(m.side, side);
    assert!(bundle.golden_cases() > 0);
    let golden = golden(dir);
    let mut p = OnnxPredictor::with_engine(bundle, engine).unwrap();
    assert_eq!(p.engine(), engine);
    assert_eq!(
        p.id(),
        match m.architecture {
            Architecture::Fc => PredictorId::Fc,
            Architecture::Resnet => PredictorId::ResNet,
            Architecture::Lstm => PredictorId::Lstm,
        }
    );
    let n = schema.len();
    let h = m.horizon;
    for case in &golden.cases {
        // The predictor fed a golden case's rows as real samples
        // reproduces the training side's outputs over the horizon.
        p.reset();
        for (seq, input) in case.input.iter().enumerate() {
            p.observe(seq as u64, &full_row(bundle, n, input, 0.25))
                .unwrap();
        }
        let (mut fm, mut fv) = (vec![0.0; h * n], vec![0.0; h * n]);
        p.forecast(h, &mut fm, &mut fv).unwrap();
        assert_matches_golden(
            bundle,
            golden.tolerance,
            &case.mean,
            &case.variance,
            &fm,
            &fv,
            h,
        );
        // Consecutive predictions are the forecast's rows.
        let next = case.input.len() as u64;
        for k in 0..h {
            let (mut mm, mut vv) = (vec![0.0; n], vec![0.0; n]);
            // Preparing ahead (every other step) changes no result.
            if k % 2 == 0 {
                p.prepare().unwrap();
            }
            p.predict_next(next + k as u64, &mut mm, &mut vv).unwrap();
            assert_eq!(&mm[..], &fm[k * n..(k + 1) * n], "{arch} row {k}");
            assert_eq!(&vv[..], &fv[k * n..(k + 1) * n], "{arch} row {k}");
        }
    }
    // A sample that went missing and arrived late leaves the predictor
    // as if it had been on time (the LSTM replays from its saved state).
    let case = &golden.cases[0];
    if case.input.len() >= 3 {
        p.reset();
        // Window networks need a full window before the missing sample;
        // the LSTM starts from the zero state as the golden case does.
        let prefix: Vec<&Vec<f64>> = if m.architecture.is_windowed() {
            vec![&case.input[1]; m.window]
        } else {
            Vec::new()
        };
        let rows: Vec<&Vec<f64>> = prefix.into_iter().chain(&case.input).collect();
        let missing = rows.len() - 2;
        for (seq, input) in rows.iter().enumerate() {
            let row = full_row(bundle, n, input, 0.25);
            if seq == missing {
                let (mut mm, mut vv) = (vec![0.0; n], vec![0.0; n]);
                p.predict_next(seq as u64, &mut mm, &mut vv).unwrap();
            } else {
                p.observe(seq as u64, &row).unwrap();
            }
        }
        p.correct(missing as u64, &full_row(bundle, n, rows[missing], 0.25))
            .unwrap();
        let (mut fm, mut fv) = (vec![0.0; h * n], vec![0.0; h * n]);
        p.forecast(h, &mut fm, &mut fv).unwrap();
        assert_matches_golden(
            bundle,
            golden.tolerance,
            &case.mean,
            &case.variance,
            &fm,
            &fv,
            h,
        );
    }
}

#[test]
fn operator_bundles_reproduce_their_golden_outputs_through_the_predictor() {
    check_side(Side::Operator);
}

#[test]
fn robot_bundles_reproduce_their_golden_outputs_through_the_predictor() {
    check_side(Side::Robot);
}

/// The static plan and tract's plan, fed the same stream (every seventh
/// sample missing and arriving two samples late), make the same
/// predictions: means within 1e-4 output standard deviations, variances
/// within 1e-3 relative (the engines sum in different orders).
#[test]
fn static_and_tract_engines_make_the_same_predictions_on_a_stream() {
    for side in [Side::Operator, Side::Robot] {
        let schema = Schema::paper_default(side);
        for arch in ["fc", "resnet", "lstm"] {
            let Some(dir) = bundle_dir(side, arch) else {
                continue;
            };
            let bundle = Bundle::load(&dir, &schema).unwrap();
            let m = bundle.metadata().clone();
            let mut fast = OnnxPredictor::with_engine(&bundle, Engine::StaticPlan).unwrap();
            let mut reference = OnnxPredictor::with_engine(&bundle, Engine::Tract).unwrap();
            let n = schema.len();
            let (mean, std) = (&m.normalisation.input.mean, &m.normalisation.input.std);
            let row = |seq: u64| {
                let mut row = vec![0.0; n];
                for (j, &c) in bundle.input_columns().iter().enumerate() {
                    let phase = seq as f64 * 0.01 * (1.0 + j as f64 * 0.37);
                    row[c] = mean[j] + std[j] * phase.sin();
                }
                row
            };
            let out_std: Vec<f64> = (0..n)
                .map(|c| {
                    let j = bundle
                        .output_columns()
                        .iter()
                        .position(|&o| o == c)
                        .unwrap();
                    m.normalisation.output.std[j]
                })
                .collect();
            let mut compared = 0;
            let mut late = Vec::new();
            for seq in 0..300u64 {
                if seq % 7 == 6 && seq > 20 {
                    let (mut a, mut va) = (vec![0.0; n], vec![0.0; n]);
                    let (mut b, mut vb) = (vec![0.0; n], vec![0.0; n]);
                    fast.predict_next(seq, &mut a, &mut va).unwrap();
                    reference.predict_next(seq, &mut b, &mut vb).unwrap();
                    for c in 0..n {
                        assert!(
                            (a[c] - b[c]).abs() <= 1e-4 * out_std[c],
                            "{side} {arch} seq {seq} mean[{c}]: {} vs {}",
                            a[c],
                            b[c]
                        );
                        assert!(
                            (va[c] - vb[c]).abs() <= 1e-3 * vb[c].abs(),
                            "{side} {arch} seq {seq} variance[{c}]: {} vs {}",
                            va[c],
                            vb[c]
                        );
                    }
                    compared += 1;
                    late.push(seq);
                } else {
                    fast.observe(seq, &row(seq)).unwrap();
                    reference.observe(seq, &row(seq)).unwrap();
                }
                if let Some(&missed) = late.first()
                    && seq == missed + 2
                {
                    fast.correct(missed, &row(missed)).unwrap();
                    reference.correct(missed, &row(missed)).unwrap();
                    late.remove(0);
                }
            }
            assert!(
                compared > 30,
                "{side} {arch}: {compared} predictions compared"
            );
        }
    }
}

/// A copy of a committed bundle in a fresh temporary directory.
struct Scratch(PathBuf);

impl Scratch {
    fn of(source: &Path, name: &str) -> Scratch {
        let dir =
            std::env::temp_dir().join(format!("tactile-predictor-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for file in ["bundle.json", "model.onnx", "golden.json"] {
            std::fs::copy(source.join(file), dir.join(file)).unwrap();
        }
        Scratch(dir)
    }

    fn edit_json(&self, file: &str, edit: impl FnOnce(&mut Value)) {
        let path = self.0.join(file);
        let mut v: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        edit(&mut v);
        std::fs::write(&path, serde_json::to_vec(&v).unwrap()).unwrap();
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn mismatch_field(result: Result<Bundle, BundleError>) -> String {
    match result {
        Err(BundleError::Mismatch { field, .. }) | Err(BundleError::Invalid { field, .. }) => field,
        other => panic!("expected a field mismatch, got {other:?}"),
    }
}

#[test]
fn bad_bundles_are_rejected_naming_the_field() {
    let schema = Schema::paper_default(Side::Operator);
    for arch in ["fc", "lstm"] {
        let Some(source) = bundle_dir(Side::Operator, arch) else {
            continue;
        };

        let s = Scratch::of(&source, &format!("{arch}-version"));
        s.edit_json("bundle.json", |v| v["format_version"] = 2.into());
        assert!(matches!(
            Bundle::load(&s.0, &schema),
            Err(BundleError::UnsupportedVersion {
                found: 2,
                supported: 1
            })
        ));

        let s = Scratch::of(&source, &format!("{arch}-channel"));
        s.edit_json("bundle.json", |v| {
            v["input_channels"][0] = "operator.q_x".into()
        });
        assert_eq!(
            mismatch_field(Bundle::load(&s.0, &schema)),
            "input_channels[0]"
        );

        let s = Scratch::of(&source, &format!("{arch}-schema"));
        s.edit_json("bundle.json", |v| {
            v["schema"]["channels"][2]["name"] = "p_w".into()
        });
        assert_eq!(
            mismatch_field(Bundle::load(&s.0, &schema)),
            "schema.channels[2].name"
        );

        assert_eq!(
            mismatch_field(Bundle::load(&source, &Schema::paper_default(Side::Robot))),
            "side"
        );

        let s = Scratch::of(&source, &format!("{arch}-shape"));
        let (field, expected) = if arch == "lstm" {
            s.edit_json("bundle.json", |v| {
                let hidden = v["lstm"]["hidden"].as_u64().unwrap();
                v["lstm"]["hidden"] = (hidden + 1).into();
            });
            ("model.onnx:input[h0].shape", ())
        } else {
            s.edit_json("bundle.json", |v| {
                let window = v["window"].as_u64().unwrap();
                v["window"] = (window + 1).into();
            });
            ("model.onnx:input[input].shape", ())
        };
        let () = expected;
        assert_eq!(mismatch_field(Bundle::load(&s.0, &schema)), field);

        let s = Scratch::of(&source, &format!("{arch}-horizon"));
        s.edit_json("bundle.json", |v| {
            let horizon = v["horizon"].as_u64().unwrap();
            v["horizon"] = (horizon + 1).into();
        });
        assert_eq!(
            mismatch_field(Bundle::load(&s.0, &schema)),
            "model.onnx:output[mean].shape"
        );

        let s = Scratch::of(&source, &format!("{arch}-corrupt"));
        let bytes = std::fs::read(s.0.join("model.onnx")).unwrap();
        std::fs::write(s.0.join("model.onnx"), &bytes[..bytes.len() / 2]).unwrap();
        assert!(matches!(
            Bundle::load(&s.0, &schema),
            Err(BundleError::Onnx { .. })
        ));

        let s = Scratch::of(&source, &format!("{arch}-golden"));
        s.edit_json("golden.json", |v| {
            let x = v["cases"][0]["mean"][0][0].as_f64().unwrap();
            v["cases"][0]["mean"][0][0] = (x + 1.0 + x.abs()).into();
        });
        assert!(matches!(
            Bundle::load(&s.0, &schema),
            Err(BundleError::Golden {
                case: 0,
                output: "mean",
                step: 0,
                channel: 0,
                ..
            })
        ));

        let s = Scratch::of(&source, &format!("{arch}-json"));
        std::fs::write(s.0.join("bundle.json"), b"{ \"format_version\": 1, ").unwrap();
        assert!(matches!(
            Bundle::load(&s.0, &schema),
            Err(BundleError::Json { .. })
        ));

        let s = Scratch::of(&source, &format!("{arch}-missing"));
        std::fs::remove_file(s.0.join("golden.json")).unwrap();
        assert!(matches!(
            Bundle::load(&s.0, &schema),
            Err(BundleError::Io { ref path, .. }) if path.ends_with("golden.json")
        ));
    }
}

#[test]
fn a_bundle_for_another_schema_is_refused_naming_both_schemas() {
    let Some(source) = bundle_dir(Side::Robot, "fc") else {
        return;
    };
    let one_dof = Schema::one_dof(Side::Robot);
    let Err(BundleError::Mismatch {
        field,
        expected,
        found,
    }) = Bundle::load(&source, &one_dof)
    else {
        panic!("a 9-channel bundle must be refused for a 1-DOF side");
    };
    assert_eq!(field, "schema.channels");
    assert!(expected.contains("[p_x, v_x, f_x]"), "{expected}");
    assert!(
        found.contains("p_x, p_y, p_z") && found.contains("(9 channels)"),
        "{found}"
    );
}

#[test]
fn a_bundle_trained_at_another_rate_is_refused_by_the_rate_check() {
    let Some(source) = bundle_dir(Side::Robot, "fc") else {
        return;
    };
    let s = Scratch::of(&source, "rate-500");
    s.edit_json("bundle.json", |v| v["sample_rate_hz"] = 500.0.into());
    let spec = PredictorSpec::Chain {
        members: vec![PredictorSpec::Onnx {
            bundle: s.0.clone(),
            optional: false,
        }],
        variance_bound: tactile_predictor::VarianceBound::Scalar(1.0),
        select: tactile_predictor::Selection::First,
        half_life: tactile_predictor::DEFAULT_HALF_LIFE,
    };
    spec.check_sample_rate(500.0).unwrap();
    let err = spec.check_sample_rate(1000.0).unwrap_err().to_string();
    assert!(
        err.contains("members[0].bundle") && err.contains("sample_rate_hz"),
        "{err}"
    );
    assert!(err.contains("1000 Hz") && err.contains("500 Hz"), "{err}");

    s.edit_json("bundle.json", |v| v["sample_rate_hz"] = (-1.0).into());
    assert_eq!(
        mismatch_field(Bundle::load(&s.0, &Schema::paper_default(Side::Robot))),
        "sample_rate_hz"
    );
}
