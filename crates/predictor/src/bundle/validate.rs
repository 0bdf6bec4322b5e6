//! Checks of `bundle.json` against the gateway's schema, and the reading
//! and parsing every bundle file shares; each failure names the field.

use std::fmt::Display;
use std::path::Path;

use tactile_signal::Schema;

use super::metadata::{Architecture, BUNDLE_FORMAT_VERSION, BundleMetadata};
use crate::error::BundleError;

pub(super) fn mismatch(
    field: impl Into<String>,
    expected: impl Display,
    found: impl Display,
) -> BundleError {
    BundleError::Mismatch {
        field: field.into(),
        expected: expected.to_string(),
        found: found.to_string(),
    }
}

pub(super) fn invalid(field: impl Into<String>, message: impl Into<String>) -> BundleError {
    BundleError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

pub(super) fn read(path: &Path) -> Result<Vec<u8>, BundleError> {
    std::fs::read(path).map_err(|source| BundleError::Io {
        path: path.to_owned(),
        source,
    })
}

pub(super) fn parse_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    bytes: &[u8],
) -> Result<T, BundleError> {
    serde_json::from_slice(bytes).map_err(|e| BundleError::Json {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// Parses `bundle.json` (at `path`, contents `bytes`), its
/// `format_version` first: a later version may change any other field.
pub(super) fn parse_metadata(path: &Path, bytes: &[u8]) -> Result<BundleMetadata, BundleError> {
    let version: serde_json::Value = parse_json(path, bytes)?;
    match version.get("format_version").and_then(|v| v.as_u64()) {
        Some(BUNDLE_FORMAT_VERSION) => parse_json(path, bytes),
        Some(found) => Err(BundleError::UnsupportedVersion {
            found,
            supported: BUNDLE_FORMAT_VERSION,
        }),
        None => Err(invalid(
            "format_version",
            "missing or not a non-negative integer",
        )),
    }
}

fn channel_list(schema: &Schema) -> String {
    let names: Vec<&str> = schema.names().collect();
    format!("[{}] ({} channels)", names.join(", "), names.len())
}

/// Validates `bundle.json` against the gateway's schema; returns the schema
/// columns of the inputs and of the outputs.
pub(super) fn check_metadata(
    m: &BundleMetadata,
    expected: &Schema,
) -> Result<(Vec<usize>, Vec<usize>), BundleError> {
    if m.side != expected.side {
        return Err(mismatch("side", expected.side, m.side));
    }
    if m.schema.side != m.side {
        return Err(mismatch("schema.side", m.side, m.schema.side));
    }
    if !(m.sample_rate_hz.is_finite() && m.sample_rate_hz > 0.0) {
        return Err(invalid(
            "sample_rate_hz",
            format!("{} is not a positive, finite rate", m.sample_rate_hz),
        ));
    }
    if m.schema.channels.len() != expected.channels.len() {
        // Both schemas in full: a count alone does not say which side is wrong.
        return Err(mismatch(
            "schema.channels",
            format!("the configured schema {}", channel_list(expected)),
            format!("the bundle's schema {}", channel_list(&m.schema)),
        ));
    }
    for (i, (want, have)) in expected.channels.iter().zip(&m.schema.channels).enumerate() {
        if want.name != have.name {
            return Err(mismatch(
                format!("schema.channels[{i}].name"),
                &want.name,
                &have.name,
            ));
        }
        if want.kind != have.kind {
            return Err(mismatch(
                format!("schema.channels[{i}].kind"),
                format!("{:?}", want.kind),
                format!("{:?}", have.kind),
            ));
        }
        if want.axis != have.axis {
            return Err(mismatch(
                format!("schema.channels[{i}].axis"),
                format!("{:?}", want.axis),
                format!("{:?}", have.axis),
            ));
        }
        if want.unit != have.unit {
            return Err(mismatch(
                format!("schema.channels[{i}].unit"),
                &want.unit,
                &have.unit,
            ));
        }
    }
    let columns = |field: &str, names: &[String]| -> Result<Vec<usize>, BundleError> {
        if names.is_empty() {
            return Err(invalid(field, "no channel"));
        }
        let mut columns = Vec::with_capacity(names.len());
        for (i, name) in names.iter().enumerate() {
            let column = expected.index_of_qualified(name).map_err(|_| {
                let known: Vec<String> = (0..expected.len())
                    .filter_map(|c| expected.qualified_name(c))
                    .collect();
                mismatch(
                    format!("{field}[{i}]"),
                    format!("one of {}", known.join(", ")),
                    name,
                )
            })?;
            if let Some(first) = columns.iter().position(|&c| c == column) {
                return Err(invalid(
                    format!("{field}[{i}]"),
                    format!("{name} repeats {field}[{first}]"),
                ));
            }
            columns.push(column);
        }
        Ok(columns)
    };
    let inputs = columns("input_channels", &m.input_channels)?;
    let outputs = columns("output_channels", &m.output_channels)?;
    if outputs.len() != expected.len() {
        let missing: Vec<String> = (0..expected.len())
            .filter(|c| !outputs.contains(c))
            .filter_map(|c| expected.qualified_name(c))
            .collect();
        return Err(mismatch(
            "output_channels",
            format!("all {} channels of the side", expected.len()),
            format!("{} channels, missing {}", outputs.len(), missing.join(", ")),
        ));
    }
    if m.window == 0 {
        return Err(invalid("window", "must be at least 1"));
    }
    if m.horizon == 0 {
        return Err(invalid("horizon", "must be at least 1"));
    }
    match (m.architecture, m.lstm) {
        (Architecture::Lstm, None) => {
            return Err(invalid("lstm", "required for architecture = \"lstm\""));
        }
        (Architecture::Lstm, Some(shape)) => {
            if m.window != 1 {
                return Err(mismatch(
                    "window",
                    "1 (the streaming LSTM takes one step per call)",
                    m.window,
                ));
            }
            if shape.layers == 0 || shape.hidden == 0 {
                return Err(invalid("lstm", "layers and hidden must be at least 1"));
            }
        }
        (_, Some(_)) => {
            return Err(invalid("lstm", "present only for architecture = \"lstm\""));
        }
        (_, None) => {}
    }
    if m.outputs != "mean_log_variance" {
        return Err(mismatch(
            "outputs",
            "\"mean_log_variance\"",
            format!("{:?}", m.outputs),
        ));
    }
    let n = &m.normalisation;
    for (field, values, len) in [
        ("normalisation.input_mean", &n.input.mean, inputs.len()),
        ("normalisation.input_std", &n.input.std, inputs.len()),
        ("normalisation.output_mean", &n.output.mean, outputs.len()),
        ("normalisation.output_std", &n.output.std, outputs.len()),
    ] {
        if values.len() != len {
            return Err(mismatch(
                field,
                format!("{len} values (one per channel)"),
                format!("{} values", values.len()),
            ));
        }
        let is_std = field.ends_with("_std");
        if let Some(i) = values
            .iter()
            .position(|v| !v.is_finite() || (is_std && *v <= 0.0))
        {
            return Err(invalid(
                format!("{field}[{i}]"),
                if is_std {
                    "must be finite and > 0"
                } else {
                    "must be finite"
                },
            ));
        }
    }
    Ok((inputs, outputs))
}
