//! `model.onnx`: its declared inputs and outputs checked against the
//! metadata, the graph fixed for batch 1, decluttered and compiled to both
//! plans.

use std::fmt::Display;
use std::path::Path;

use tract_onnx::pb;
use tract_onnx::prelude::*;

use super::metadata::{Architecture, BundleMetadata, LstmShape};
use super::validate::mismatch;
use crate::error::{BundleError, tract_message};
use tactile_plan::{StaticPlan, Unsupported};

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

/// The network of a bundle, ready to run: tract's optimised plan, and the
/// static plan when the decluttered graph compiles to one.
#[derive(Debug, Clone)]
pub(crate) struct Plans {
    pub(crate) tract: Arc<TypedSimplePlan>,
    pub(crate) static_plan: Result<Arc<StaticPlan>, Unsupported>,
    /// Shapes of the model's inputs, in model order.
    pub(crate) input_shapes: Vec<Vec<usize>>,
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
pub(super) fn load_network(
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
