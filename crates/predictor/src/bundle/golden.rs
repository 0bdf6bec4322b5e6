//! `golden.json`: inputs with the outputs the training side computed,
//! replayed on every engine when a bundle loads.

use serde::{Deserialize, Serialize};

use super::Bundle;
use super::validate::{invalid, mismatch};
use crate::bundle::Engine;
use crate::error::BundleError;
use crate::onnx::Network;

/// One golden case (`golden.json: cases[i]`), raw units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoldenCase {
    /// Input rows (window rows, or LSTM steps), each `n_in` values.
    pub input: Vec<Vec<f64>>,
    /// Expected mean, `horizon` rows of `n_out`.
    pub mean: Vec<Vec<f64>>,
    /// Expected variance, `horizon` rows of `n_out`.
    pub variance: Vec<Vec<f64>>,
}

/// The contents of `golden.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Golden {
    /// Tolerance relative to `max(1, |expected|)`.
    pub tolerance: f64,
    /// The cases.
    pub cases: Vec<GoldenCase>,
}

/// Runs every case of `golden` through `bundle`'s network on `engine`;
/// a computed value passes when `|found − expected| ≤ tolerance ·
/// max(1, |expected|)`.
pub(super) fn check_golden(
    bundle: &Bundle,
    golden: &Golden,
    engine: Engine,
) -> Result<(), BundleError> {
    let m = bundle.metadata();
    if !(golden.tolerance.is_finite() && golden.tolerance > 0.0) {
        return Err(invalid(
            "golden.json: tolerance",
            "must be a finite number > 0",
        ));
    }
    if golden.cases.is_empty() {
        return Err(invalid("golden.json: cases", "no golden case"));
    }
    let onnx_error = |message: String| BundleError::Onnx {
        path: bundle.dir().join("model.onnx"),
        message,
    };
    let (n_in, n_out) = (m.input_channels.len(), m.output_channels.len());
    let mut runner = Network::new(bundle, engine).map_err(onnx_error)?;
    let mut mean = vec![0.0; m.horizon * n_out];
    let mut variance = vec![0.0; m.horizon * n_out];
    for (k, case) in golden.cases.iter().enumerate() {
        let field = |what: &str| format!("golden.json: cases[{k}].{what}");
        if m.architecture.is_windowed() && case.input.len() != m.window {
            return Err(mismatch(
                field("input"),
                format!("{} rows (window)", m.window),
                format!("{} rows", case.input.len()),
            ));
        }
        if case.input.is_empty() {
            return Err(invalid(field("input"), "no input row"));
        }
        if let Some(r) = case.input.iter().position(|row| row.len() != n_in) {
            return Err(mismatch(
                field(&format!("input[{r}]")),
                format!("{n_in} values (input_channels)"),
                format!("{} values", case.input[r].len()),
            ));
        }
        for (name, rows) in [("mean", &case.mean), ("variance", &case.variance)] {
            if rows.len() != m.horizon {
                return Err(mismatch(
                    field(name),
                    format!("{} rows (horizon)", m.horizon),
                    format!("{} rows", rows.len()),
                ));
            }
            if let Some(r) = rows.iter().position(|row| row.len() != n_out) {
                return Err(mismatch(
                    field(&format!("{name}[{r}]")),
                    format!("{n_out} values (output_channels)"),
                    format!("{} values", rows[r].len()),
                ));
            }
        }
        runner
            .run_rows(
                case.input.iter().map(|r| r.as_slice()),
                &mut mean,
                &mut variance,
            )
            .map_err(|e| onnx_error(format!("{engine} engine: {e}")))?;
        for (output, rows, computed) in [
            ("mean", &case.mean, &mean),
            ("variance", &case.variance, &variance),
        ] {
            for (step, row) in rows.iter().enumerate() {
                for (channel, &expected) in row.iter().enumerate() {
                    let found = computed[step * n_out + channel];
                    let allowed = golden.tolerance * expected.abs().max(1.0);
                    // False for a NaN on either side, so NaN fails.
                    let close = (found - expected).abs() <= allowed;
                    if !close {
                        return Err(BundleError::Golden {
                            engine,
                            case: k,
                            output,
                            step,
                            channel,
                            expected,
                            found,
                            tolerance: golden.tolerance,
                        });
                    }
                }
            }
        }
    }
    Ok(())
}
