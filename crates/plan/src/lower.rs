//! Lowering a tract graph to instructions over arena ranges.

use std::collections::HashMap;
use std::ops::Range;
use std::sync::Arc;

use tract_core::ops::array::{Slice, TypedConcat};
use tract_core::ops::binary::{BinMiniOp, TypedBinOp};
use tract_core::ops::change_axes::AxisOp;
use tract_core::ops::einsum::EinSum;
use tract_core::ops::konst::Const;
use tract_core::ops::lstm_cell::LstmEpilogue;
use tract_core::ops::math::{Add, Div, Max, Min, Mul, Sub};
use tract_core::ops::source::TypedSource;
use tract_core::prelude::*;
use tract_core::tract_linalg::routines::Func;

use crate::SimdLevel;
use crate::error::{Unsupported, UnsupportedReason as Reason, tract_message};
use crate::index::{broadcast_position, for_each_index, position};
use crate::ir::{BinaryLayout, BinaryOp, Instr, StaticPlan};
use crate::kernel::Lanes;

/// A value of the graph during compilation.
#[derive(Clone)]
pub(crate) struct Value {
    /// Where it lives in the arena; `None` for a constant not read from the
    /// arena yet.
    range: Option<Range<usize>>,
    pub(crate) konst: Option<Arc<Tensor>>,
}

pub(crate) struct Compiler {
    /// Lanes of the SIMD vectors the kernels run on.
    pub(crate) lanes: usize,
    values: HashMap<OutletId, Value>,
    init: Vec<f32>,
    pub(crate) program: Vec<Instr>,
}

impl BinaryOp {
    /// The operator a tract binary mini-op is, recognised by its type.
    fn of(op: &dyn BinMiniOp) -> Option<BinaryOp> {
        Some(if op.is::<Add>() {
            BinaryOp::Add
        } else if op.is::<Sub>() {
            BinaryOp::Sub
        } else if op.is::<Mul>() {
            BinaryOp::Mul
        } else if op.is::<Div>() {
            BinaryOp::Div
        } else if op.is::<Max>() {
            BinaryOp::Max
        } else if op.is::<Min>() {
            BinaryOp::Min
        } else {
            return None;
        })
    }
}

pub(crate) fn f32_data(tensor: &Tensor) -> Result<&[f32], Reason> {
    if tensor.datum_type() != f32::datum_type() {
        return Err(Reason::ElementType {
            datum_type: tensor.datum_type(),
        });
    }
    tensor
        .as_plain_ram()
        .ok_or(Reason::ConstantNotInMemory)?
        .as_slice::<f32>()
        .map_err(|e| Reason::Tract {
            message: tract_message(&e),
        })
}

fn concrete_shape(fact: &TypedFact) -> Result<Vec<usize>, Reason> {
    if fact.datum_type != f32::datum_type() {
        return Err(Reason::ElementType {
            datum_type: fact.datum_type,
        });
    }
    fact.shape
        .as_concrete()
        .map(<[usize]>::to_vec)
        .ok_or_else(|| Reason::SymbolicShape {
            shape: format!("{:?}", fact.shape),
        })
}

fn tract_reason(e: TractError) -> Reason {
    Reason::Tract {
        message: tract_message(&e),
    }
}

impl Compiler {
    pub(crate) fn allocate(&mut self, len: usize) -> Result<Range<usize>, Reason> {
        let start = self.init.len();
        if start + len > u32::MAX as usize {
            return Err(Reason::ArenaTooLarge);
        }
        self.init.resize(start + len, 0.0);
        Ok(start..start + len)
    }

    pub(crate) fn value(&self, outlet: OutletId) -> Result<&Value, Reason> {
        self.values
            .get(&outlet)
            .ok_or_else(|| Reason::UncompiledInput {
                input: format!("{outlet:?}"),
            })
    }

    /// The arena range of `outlet`, placing a constant there on first use.
    pub(crate) fn range(&mut self, outlet: OutletId) -> Result<Range<usize>, Reason> {
        let value = self.value(outlet)?.clone();
        if let Some(range) = value.range {
            return Ok(range);
        }
        let Some(tensor) = value.konst else {
            return Err(Reason::UncompiledInput {
                input: format!("{outlet:?}"),
            });
        };
        let data = f32_data(&tensor)?;
        let range = self.allocate(data.len())?;
        self.init[range.clone()].copy_from_slice(data);
        if let Some(v) = self.values.get_mut(&outlet) {
            v.range = Some(range.clone());
        }
        Ok(range)
    }

    pub(crate) fn define(&mut self, outlet: OutletId, range: Range<usize>) {
        self.values.insert(
            outlet,
            Value {
                range: Some(range),
                konst: None,
            },
        );
    }

    fn compile_node(
        &mut self,
        node: &TypedNode,
        in_shapes: &[Vec<usize>],
        out_shapes: &[Vec<usize>],
    ) -> Result<(), Reason> {
        let out0 = OutletId::new(node.id, 0);
        let out_len = |i: usize| out_shapes[i].iter().product::<usize>();
        if node.op_as::<TypedSource>().is_some() {
            let range = self.allocate(out_len(0))?;
            self.define(out0, range);
        } else if let Some(konst) = node.op_as::<Const>() {
            let tensor = Arc::clone(konst.val());
            f32_data(&tensor)?;
            self.values.insert(
                out0,
                Value {
                    range: None,
                    konst: Some(tensor),
                },
            );
        } else if let Some(bin) = node.op_as::<TypedBinOp>() {
            let op = BinaryOp::of(&*bin.0).ok_or(Reason::BinaryOperator { op: bin.0.name() })?;
            if bin.1.is_some() {
                return Err(Reason::Quantised {
                    op: "binary operator",
                });
            }
            self.binary(node, op, in_shapes, &out_shapes[0])?;
        } else if let Some(slice) = node.op_as::<Slice>() {
            self.slice(node, slice, &in_shapes[0], &out_shapes[0])?;
        } else if let Some(concat) = node.op_as::<TypedConcat>() {
            self.concat(node, concat.axis, in_shapes, &out_shapes[0])?;
        } else if let Some(axis_op) = node.op_as::<AxisOp>() {
            self.axis_op(node, axis_op, &in_shapes[0], &out_shapes[0])?;
        } else if let Some(einsum) = node.op_as::<EinSum>() {
            if einsum.q_params.is_some() || einsum.operating_dt != f32::datum_type() {
                return Err(Reason::Quantised { op: "einsum" });
            }
            self.einsum(node, einsum, in_shapes, &out_shapes[0])?;
        } else if let Some(cell) = node.op_as::<LstmEpilogue>() {
            self.lstm_cell(node, cell.hidden)?;
        } else {
            return Err(Reason::Operator {
                op: node.op().name().into_owned(),
            });
        }
        Ok(())
    }

    fn binary(
        &mut self,
        node: &TypedNode,
        op: BinaryOp,
        in_shapes: &[Vec<usize>],
        out_shape: &[usize],
    ) -> Result<(), Reason> {
        let a = self.range(node.inputs[0])?;
        let b = self.range(node.inputs[1])?;
        let n = out_shape.iter().product::<usize>();
        let layout = if a.len() == n && b.len() == n && in_shapes[0] == in_shapes[1] {
            BinaryLayout::Dense(a.start, b.start)
        } else if a.len() == n && b.len() == 1 && in_shapes[0] == out_shape {
            BinaryLayout::DenseScalar(a.start, b.start)
        } else if a.len() == 1 && b.len() == n && in_shapes[1] == out_shape {
            BinaryLayout::ScalarDense(a.start, b.start)
        } else {
            let (mut ia, mut ib) = (Vec::with_capacity(n), Vec::with_capacity(n));
            for_each_index(out_shape, |index| {
                ia.push(position(a.start + broadcast_position(index, &in_shapes[0])));
                ib.push(position(b.start + broadcast_position(index, &in_shapes[1])));
            });
            BinaryLayout::Indexed(ia, ib)
        };
        let out = self.allocate(n)?;
        self.program.push(Instr::Binary {
            op,
            layout,
            out: out.clone(),
        });
        self.define(OutletId::new(node.id, 0), out);
        Ok(())
    }

    fn lstm_cell(&mut self, node: &TypedNode, hidden: usize) -> Result<(), Reason> {
        let preact = self.range(node.inputs[0])?;
        let c_prev = self.range(node.inputs[1])?;
        if c_prev.len() != hidden || preact.len() != 4 * hidden {
            return Err(Reason::LstmBatch {
                rows: c_prev.len() / hidden.max(1),
            });
        }
        let work = self.allocate(4 * hidden)?;
        let h = self.allocate(hidden)?;
        let c = self.allocate(hidden)?;
        self.program.push(Instr::LstmCell {
            node: node.name.clone(),
            hidden,
            preact,
            c_prev,
            work,
            h: h.clone(),
            c: c.clone(),
        });
        self.define(OutletId::new(node.id, 0), h);
        self.define(OutletId::new(node.id, 1), c);
        Ok(())
    }
}

impl StaticPlan {
    /// Compiles a decluttered model with concrete `f32` shapes for the
    /// widest instruction set this machine has.
    ///
    /// # Errors
    /// [`Unsupported`] naming the first node (in evaluation order) the plan
    /// does not cover, and why.
    pub fn compile(model: &TypedModel) -> Result<StaticPlan, Unsupported> {
        StaticPlan::compile_at(model, SimdLevel::detected())
    }

    /// Compiles a decluttered model with concrete `f32` shapes for the
    /// instruction set `level`.
    ///
    /// # Errors
    /// As [`StaticPlan::compile`], and [`UnsupportedReason::SimdLevel`]
    /// (with no node) when this machine lacks `level`.
    ///
    /// [`UnsupportedReason::SimdLevel`]: crate::UnsupportedReason::SimdLevel
    pub fn compile_at(model: &TypedModel, level: SimdLevel) -> Result<StaticPlan, Unsupported> {
        let graph = |e: TractError| Unsupported::graph(tract_reason(e));
        let arch = level
            .arch()
            .ok_or(Unsupported::graph(Reason::SimdLevel { level }))?;
        let mut compiler = Compiler {
            lanes: arch.dispatch(Lanes),
            values: HashMap::new(),
            init: Vec::new(),
            program: Vec::new(),
        };
        for id in model.eval_order().map_err(graph)? {
            let node = &model.nodes()[id];
            let at = |reason| Unsupported::at(&node.name, reason);
            let shapes = |outlets: &mut dyn Iterator<Item = OutletId>| {
                outlets
                    .map(|o| {
                        model
                            .outlet_fact(o)
                            .map_err(tract_reason)
                            .and_then(concrete_shape)
                    })
                    .collect::<Result<Vec<_>, Reason>>()
            };
            let in_shapes = shapes(&mut node.inputs.iter().copied()).map_err(at)?;
            let out_shapes =
                shapes(&mut (0..node.outputs.len()).map(|i| OutletId::new(id, i))).map_err(at)?;
            compiler
                .compile_node(node, &in_shapes, &out_shapes)
                .map_err(at)?;
        }
        let mut interface = |outlets: &[OutletId]| {
            let mut ranges = Vec::with_capacity(outlets.len());
            let mut facts = Vec::with_capacity(outlets.len());
            for &o in outlets {
                ranges.push(compiler.range(o).map_err(Unsupported::graph)?);
                facts.push(model.outlet_fact(o).map_err(graph)?.clone());
            }
            Ok::<_, Unsupported>((ranges, facts))
        };
        let (inputs, input_facts) = interface(model.input_outlets().map_err(graph)?)?;
        let (outputs, output_facts) = interface(model.output_outlets().map_err(graph)?)?;
        let kernel = |f: Func| f.ew_f32().map_err(graph);
        Ok(StaticPlan {
            program: compiler.program,
            init: compiler.init,
            inputs,
            outputs,
            input_facts,
            output_facts,
            sigmoid: kernel(Func::Sigmoid)?,
            tanh: kernel(Func::Tanh)?,
            level,
            arch,
        })
    }
}
