use std::fmt::Display;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tactile_plan::{StaticPlan, Unsupported};
use tactile_signal::{Schema, Side};
use tract_onnx::pb;
use tract_onnx::prelude::*;

use crate::error::{BundleError, tract_message};

/// The bundle format version this crate reads (`docs/bundle.md`).
pub const BUNDLE_FORMAT_VERSION: u64 = 1;

/// The network family of a bundle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Architecture {
    /// Fully connected network on a window.
    Fc,
    /// Residual MLP on a window.
    Resnet,
    /// LSTM, one time step per call, state carried explicitly.
    Lstm,
}

impl Architecture {
    /// Whether the network sees a window of samples per call (FC, ResNet)
    /// rather than one step with explicit state (LSTM).
    pub fn is_windowed(self) -> bool {
        !matches!(self, Architecture::Lstm)
    }
}

/// Normalisation statistics of the training split (`bundle.json: normalisation`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalisation {
    /// Mean per input channel.
    pub input_mean: Vec<f64>,
    /// Standard deviation per input channel.
    pub input_std: Vec<f64>,
    /// Mean per output channel.
    pub output_mean: Vec<f64>,
    /// Standard deviation per output channel.
    pub output_std: Vec<f64>,
}

/// Shape of the LSTM's state (`bundle.json: lstm`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LstmShape {
    /// Stacked layers.
    pub layers: usize,
    /// Hidden units per layer.
    pub hidden: usize,
}

/// Provenance of the network (`bundle.json: training`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Training {
    /// `sha256:<hex>` of the training split's float64 bytes.
    pub data_digest: String,
    /// `gp-sfv`, `gp-nn`, `lefo` or `lefo-sfv`.
    pub method: String,
    /// The command that regenerates the bundle.
    pub command: String,
    /// Training seed.
    pub seed: u64,
}

/// The contents of `bundle.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BundleMetadata {
    /// Always [`BUNDLE_FORMAT_VERSION`] once loaded.
    pub format_version: u64,
    /// Network family.
    pub architecture: Architecture,
    /// Side whose channels the network predicts.
    pub side: Side,
    /// The side's channel schema.
    pub schema: Schema,
    /// Qualified names (`operator.p_x`) of the input channels, in input order.
    pub input_channels: Vec<String>,
    /// Qualified names of the predicted channels, in output order.
    pub output_channels: Vec<String>,
    /// Past samples per call (1 for the streaming LSTM).
    pub window: usize,
    /// Future samples predicted per call.
    pub horizon: usize,
    /// Normalisation statistics.
    pub normalisation: Normalisation,
    /// Meaning of the output tensors; `mean_log_variance`.
    pub outputs: String,
    /// LSTM state shape; present exactly for `architecture = "lstm"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lstm: Option<LstmShape>,
    /// Provenance.
    pub training: Training,
}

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

/// Positions of the named tensors among the plan's inputs and outputs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ports {
    pub(crate) input: usize,
    pub(crate) h0: usize,
    pub(crate) c0: usize,
    pub(crate) mean: usize,
    pub(crate) log_var: usize,
    pub(crate) h1: usize,
    pub(crate) c1: usize,
}

/// Which executor runs a bundle's network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// The [`StaticPlan`]: the decluttered graph with every buffer and
    /// index table fixed at load (the default wherever the graph compiles).
    StaticPlan,
    /// tract's optimised `SimplePlan`.
    Tract,
}

impl Display for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Engine {
    /// Lower-case name (`static`, `tract`).
    pub fn name(self) -> &'static str {
        match self {
            Engine::StaticPlan => "static",
            Engine::Tract => "tract",
        }
    }
}

/// The network of a bundle, ready to run: tract's optimised plan, and the
/// static plan when the decluttered graph compiles to one.
#[derive(Debug, Clone)]
pub(crate) struct Plans {
    pub(crate) tract: Arc<TypedSimplePlan>,
    pub(crate) static_plan: Result<Arc<StaticPlan>, Unsupported>,
    /// Shapes of the model's inputs, in model order.
    pub(crate) input_shapes: Vec<Vec<usize>>,
}

/// A validated model bundle: metadata checked against the gateway's schema
/// and against the ONNX model, golden cases reproduced (on every engine
/// that can run it), the network optimised for batch 1 and ready to run.
#[derive(Debug, Clone)]
pub struct Bundle {
    dir: PathBuf,
    metadata: BundleMetadata,
    input_columns: Vec<usize>,
    output_columns: Vec<usize>,
    pub(crate) plans: Plans,
    pub(crate) ports: Ports,
    golden_cases: usize,
}

fn mismatch(field: impl Into<String>, expected: impl Display, found: impl Display) -> BundleError {
    BundleError::Mismatch {
        field: field.into(),
        expected: expected.to_string(),
        found: found.to_string(),
    }
}

fn invalid(field: impl Into<String>, message: impl Into<String>) -> BundleError {
    BundleError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

fn read(path: &Path) -> Result<Vec<u8>, BundleError> {
    std::fs::read(path).map_err(|source| BundleError::Io {
        path: path.to_owned(),
        source,
    })
}

fn parse_json<T: serde::de::DeserializeOwned>(path: &Path, bytes: &[u8]) -> Result<T, BundleError> {
    serde_json::from_slice(bytes).map_err(|e| BundleError::Json {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

impl Bundle {
    /// Loads the bundle in `dir` for a gateway whose side has schema `expected`.
    ///
    /// Checks, in order, each failure an error naming the field:
    /// `format_version`; `side` and `schema` (channel names, kinds, axes and
    /// units, in order) against `expected`; `input_channels` and
    /// `output_channels` (qualified names of `expected`'s channels, no
    /// repeats; the outputs cover every channel); `window`, `horizon`,
    /// `lstm`, `outputs` and `normalisation` (lengths, finite, positive
    /// standard deviations); the ONNX model's input and output tensor names,
    /// element types and shapes against the metadata; then runs every
    /// golden case and compares within the bundle's tolerance.
    pub fn load(dir: impl AsRef<Path>, expected: &Schema) -> Result<Bundle, BundleError> {
        let dir = dir.as_ref().to_owned();
        let meta_path = dir.join("bundle.json");
        let bytes = read(&meta_path)?;
        let version: serde_json::Value = parse_json(&meta_path, &bytes)?;
        match version.get("format_version").and_then(|v| v.as_u64()) {
            Some(BUNDLE_FORMAT_VERSION) => {}
            Some(found) => {
                return Err(BundleError::UnsupportedVersion {
                    found,
                    supported: BUNDLE_FORMAT_VERSION,
                });
            }
            None => {
                return Err(invalid(
                    "format_version",
                    "missing or not a non-negative integer",
                ));
            }
        }
        let metadata: BundleMetadata = parse_json(&meta_path, &bytes)?;
        let (input_columns, output_columns) = check_metadata(&metadata, expected)?;

        let model_path = dir.join("model.onnx");
        let model_bytes = read(&model_path)?;
        let (plans, ports) = load_network(&model_path, &model_bytes, &metadata)?;

        let golden_path = dir.join("golden.json");
        let golden: Golden = parse_json(&golden_path, &read(&golden_path)?)?;
        let bundle = Bundle {
            dir,
            metadata,
            input_columns,
            output_columns,
            plans,
            ports,
            golden_cases: golden.cases.len(),
        };
        for engine in [Engine::StaticPlan, Engine::Tract] {
            if bundle.runs_on(engine) {
                bundle.check_golden(&golden, engine)?;
            }
        }
        Ok(bundle)
    }

    /// The directory the bundle was loaded from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The validated `bundle.json`.
    pub fn metadata(&self) -> &BundleMetadata {
        &self.metadata
    }

    /// Schema column of each network input, in input order.
    pub fn input_columns(&self) -> &[usize] {
        &self.input_columns
    }

    /// Schema column of each network output, in output order.
    pub fn output_columns(&self) -> &[usize] {
        &self.output_columns
    }

    /// The engine a predictor made from this bundle runs on by default:
    /// [`Engine::StaticPlan`] when the graph compiled to a static plan.
    pub fn engine(&self) -> Engine {
        if self.plans.static_plan.is_ok() {
            Engine::StaticPlan
        } else {
            Engine::Tract
        }
    }

    /// Whether `engine` can run this bundle's network.
    pub fn runs_on(&self, engine: Engine) -> bool {
        engine == Engine::Tract || self.plans.static_plan.is_ok()
    }

    /// Why the network did not compile to a static plan, if it did not.
    pub fn static_plan_refusal(&self) -> Option<&Unsupported> {
        self.plans.static_plan.as_ref().err()
    }

    /// Number of golden cases that were reproduced.
    pub fn golden_cases(&self) -> usize {
        self.golden_cases
    }

    fn check_golden(&self, golden: &Golden, engine: Engine) -> Result<(), BundleError> {
        let m = &self.metadata;
        if !(golden.tolerance.is_finite() && golden.tolerance > 0.0) {
            return Err(invalid(
                "golden.json: tolerance",
                "must be a finite number > 0",
            ));
        }
        if golden.cases.is_empty() {
            return Err(invalid("golden.json: cases", "no golden case"));
        }
        let (n_in, n_out) = (m.input_channels.len(), m.output_channels.len());
        let mut runner =
            crate::onnx::Network::new(self, engine).map_err(|e| BundleError::Onnx {
                path: self.dir.join("model.onnx"),
                message: e,
            })?;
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
                .map_err(|e| BundleError::Onnx {
                    path: self.dir.join("model.onnx"),
                    message: format!("{engine} engine: {e}"),
                })?;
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
}

/// Validates `bundle.json` against the gateway's schema; returns the schema
/// columns of the inputs and of the outputs.
fn check_metadata(
    m: &BundleMetadata,
    expected: &Schema,
) -> Result<(Vec<usize>, Vec<usize>), BundleError> {
    if m.side != expected.side {
        return Err(mismatch("side", expected.side, m.side));
    }
    if m.schema.side != m.side {
        return Err(mismatch("schema.side", m.side, m.schema.side));
    }
    if m.schema.channels.len() != expected.channels.len() {
        return Err(mismatch(
            "schema.channels",
            format!("{} channels", expected.channels.len()),
            format!("{} channels", m.schema.channels.len()),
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
        ("normalisation.input_mean", &n.input_mean, inputs.len()),
        ("normalisation.input_std", &n.input_std, inputs.len()),
        ("normalisation.output_mean", &n.output_mean, outputs.len()),
        ("normalisation.output_std", &n.output_std, outputs.len()),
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

/// One expected dimension of a tensor: a fixed size, or the batch axis
/// (symbolic or 1 in the file, fixed to 1 here).
#[derive(Debug, Clone, Copy)]
enum Dim {
    Batch,
    Is(usize),
}

impl Display for Dim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Dim::Batch => f.write_str("batch"),
            Dim::Is(n) => write!(f, "{n}"),
        }
    }
}

fn show_dims(dims: &[Dim]) -> String {
    let parts: Vec<String> = dims.iter().map(|d| d.to_string()).collect();
    format!("[{}]", parts.join(", "))
}

fn proto_shape(info: &pb::ValueInfoProto) -> Option<(i32, Vec<String>)> {
    let pb::type_proto::Value::TensorType(t) = info.r#type.as_ref()?.value.as_ref()?;
    let shape = t.shape.as_ref()?;
    let dims = shape
        .dim
        .iter()
        .map(|d| match &d.value {
            Some(pb::tensor_shape_proto::dimension::Value::DimValue(v)) => v.to_string(),
            Some(pb::tensor_shape_proto::dimension::Value::DimParam(p)) => p.clone(),
            None => "?".to_owned(),
        })
        .collect();
    Some((t.elem_type, dims))
}

/// Checks one declared ONNX input or output against the metadata.
fn check_declared(field: &str, info: &pb::ValueInfoProto, dims: &[Dim]) -> Result<(), BundleError> {
    // ONNX TensorProto.DataType FLOAT
    const FLOAT: i32 = 1;
    let Some((elem_type, shape)) = proto_shape(info) else {
        // No declared shape: the optimised model's facts are checked instead.
        return Ok(());
    };
    if elem_type != FLOAT {
        return Err(mismatch(
            format!("{field}.elem_type"),
            "float32 (1)",
            elem_type,
        ));
    }
    // A symbolic dimension (torch's exporter names every dynamic one, and
    // names output dimensions after the op that makes them) is accepted
    // here; the optimised model's inferred facts pin it down afterwards.
    let ok = shape.len() == dims.len()
        && shape
            .iter()
            .zip(dims)
            .all(|(have, want)| match have.parse::<usize>() {
                Err(_) => true,
                Ok(have) => match want {
                    Dim::Batch => have == 1,
                    Dim::Is(n) => have == *n,
                },
            });
    if !ok {
        return Err(mismatch(
            format!("{field}.shape"),
            show_dims(dims),
            format!("[{}]", shape.join(", ")),
        ));
    }
    Ok(())
}

fn concrete(dims: &[Dim]) -> Vec<usize> {
    dims.iter()
        .map(|d| match d {
            Dim::Batch => 1,
            Dim::Is(n) => *n,
        })
        .collect()
}

/// A port's name and the dimensions the metadata implies for it.
type PortSpec = (&'static str, Vec<Dim>);

/// Parses and validates the network, declutters it for batch 1 and builds
/// both plans from the decluttered graph.
fn load_network(
    path: &Path,
    bytes: &[u8],
    m: &BundleMetadata,
) -> Result<(Plans, Ports), BundleError> {
    let onnx_error = |message: String| BundleError::Onnx {
        path: path.to_owned(),
        message,
    };
    let onnx = tract_onnx::onnx();
    // Read into memory rather than mapped, so replacing the file under a
    // running gateway (a bundle reload) cannot fault the process.
    let proto = onnx
        .proto_model_for_read(&mut &bytes[..])
        .map_err(|e| onnx_error(tract_message(&e)))?;
    let graph = proto
        .graph
        .as_ref()
        .ok_or_else(|| onnx_error("the model has no graph".into()))?;
    let opset = proto
        .opset_import
        .iter()
        .filter(|o| o.domain.is_empty() || o.domain == "ai.onnx")
        .map(|o| o.version)
        .max()
        .unwrap_or(0);
    if opset < 17 {
        return Err(mismatch("model.onnx:opset", ">= 17", opset));
    }
    let (n_in, n_out) = (m.input_channels.len(), m.output_channels.len());
    let out_dims = [Dim::Batch, Dim::Is(m.horizon), Dim::Is(n_out)];
    let (in_specs, out_specs): (Vec<PortSpec>, Vec<PortSpec>) = match (m.architecture, m.lstm) {
        (Architecture::Lstm, Some(LstmShape { layers, hidden })) => {
            let state = vec![Dim::Is(layers), Dim::Batch, Dim::Is(hidden)];
            (
                vec![
                    ("input", vec![Dim::Batch, Dim::Is(1), Dim::Is(n_in)]),
                    ("h0", state.clone()),
                    ("c0", state.clone()),
                ],
                vec![
                    ("mean", out_dims.to_vec()),
                    ("log_var", out_dims.to_vec()),
                    ("h1", state.clone()),
                    ("c1", state),
                ],
            )
        }
        _ => (
            vec![("input", vec![Dim::Batch, Dim::Is(m.window), Dim::Is(n_in)])],
            vec![("mean", out_dims.to_vec()), ("log_var", out_dims.to_vec())],
        ),
    };
    let initialisers: Vec<&str> = graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let declared_inputs: Vec<&pb::ValueInfoProto> = graph
        .input
        .iter()
        .filter(|i| !initialisers.contains(&i.name.as_str()))
        .collect();
    let names = |infos: &[&pb::ValueInfoProto]| {
        infos
            .iter()
            .map(|i| i.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let want_names =
        |specs: &[(&str, Vec<Dim>)]| specs.iter().map(|s| s.0).collect::<Vec<_>>().join(", ");
    let declared_outputs: Vec<&pb::ValueInfoProto> = graph.output.iter().collect();
    let mut input_pos = Vec::new();
    for (field, specs, declared) in [
        ("model.onnx:inputs", &in_specs, &declared_inputs),
        ("model.onnx:outputs", &out_specs, &declared_outputs),
    ] {
        if declared.len() != specs.len() {
            return Err(mismatch(field, want_names(specs), names(declared)));
        }
        for (name, dims) in specs.iter() {
            let Some(pos) = declared.iter().position(|i| i.name == *name) else {
                return Err(mismatch(field, want_names(specs), names(declared)));
            };
            let kind = if field.ends_with("inputs") {
                "input"
            } else {
                "output"
            };
            check_declared(&format!("model.onnx:{kind}[{name}]"), declared[pos], dims)?;
            if kind == "input" {
                input_pos.push(pos);
            }
        }
    }
    let mut model = onnx
        .model_for_proto_model(&proto)
        .map_err(|e| onnx_error(tract_message(&e)))?;
    for ((_, dims), &pos) in in_specs.iter().zip(&input_pos) {
        model = model
            .with_input_fact(
                pos,
                InferenceFact::dt_shape(f32::datum_type(), concrete(dims)),
            )
            .map_err(|e| onnx_error(tract_message(&e)))?;
    }
    let decluttered = model
        .into_typed()
        .and_then(|typed| typed.into_decluttered())
        .map_err(|e| onnx_error(tract_message(&e)))?;
    let static_plan = StaticPlan::compile(&decluttered).map(Arc::new);
    // In model order, where the ports index them.
    let mut input_shapes = vec![Vec::new(); in_specs.len()];
    for ((_, dims), &pos) in in_specs.iter().zip(&input_pos) {
        input_shapes[pos] = concrete(dims);
    }
    let model = decluttered
        .into_optimized()
        .map_err(|e| onnx_error(tract_message(&e)))?;
    let mut output_pos = Vec::new();
    for (name, dims) in &out_specs {
        let pos = declared_outputs
            .iter()
            .position(|o| o.name == *name)
            .unwrap_or_default();
        let fact = model
            .output_fact(pos)
            .map_err(|e| onnx_error(tract_message(&e)))?;
        let want = concrete(dims);
        if fact.datum_type != f32::datum_type() {
            return Err(mismatch(
                format!("model.onnx:output[{name}].elem_type"),
                "float32",
                format!("{:?}", fact.datum_type),
            ));
        }
        if fact.shape.as_concrete() != Some(&want[..]) {
            return Err(mismatch(
                format!("model.onnx:output[{name}].shape"),
                show_dims(dims),
                format!("{:?} (inferred for batch 1)", fact.shape),
            ));
        }
        output_pos.push(pos);
    }
    let plan = model
        .into_runnable()
        .map_err(|e| onnx_error(tract_message(&e)))?;
    let lstm = m.architecture == Architecture::Lstm;
    let ports = Ports {
        input: input_pos[0],
        h0: if lstm { input_pos[1] } else { 0 },
        c0: if lstm { input_pos[2] } else { 0 },
        mean: output_pos[0],
        log_var: output_pos[1],
        h1: if lstm { output_pos[2] } else { 0 },
        c1: if lstm { output_pos[3] } else { 0 },
    };
    let plans = Plans {
        tract: plan,
        static_plan,
        input_shapes,
    };
    Ok((plans, ports))
}
