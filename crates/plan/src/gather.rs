//! Lowering the operators that move data without arithmetic: slices,
//! concatenations and axis changes become gathers through index tables,
//! or aliases when the elements keep their order.

use tract_core::ops::array::Slice;
use tract_core::ops::change_axes::AxisOp;
use tract_core::prelude::*;

use crate::error::UnsupportedReason as Reason;
use crate::index::{for_each_index, position, strides};
use crate::ir::Instr;
use crate::lower::Compiler;

impl Compiler {
    /// `y[…, i, …] = x[…, start + i, …]` along the slice's axis.
    pub(crate) fn slice(
        &mut self,
        node: &TypedNode,
        slice: &Slice,
        in_shape: &[usize],
        out_shape: &[usize],
    ) -> Result<(), Reason> {
        let start = slice
            .start
            .as_i64()
            .and_then(|s| usize::try_from(s).ok())
            .ok_or_else(|| Reason::SliceStart {
                start: slice.start.to_string(),
            })?;
        let src = self.range(node.inputs[0])?;
        let st = strides(in_shape);
        let mut from = Vec::with_capacity(out_shape.iter().product());
        for_each_index(out_shape, |index| {
            let p: usize = index
                .iter()
                .enumerate()
                .map(|(axis, &i)| {
                    let i = if axis == slice.axis { i + start } else { i };
                    i * st[axis]
                })
                .sum();
            from.push(position(src.start + p));
        });
        self.gather(OutletId::new(node.id, 0), from)
    }

    /// The inputs one after the other along `axis`.
    pub(crate) fn concat(
        &mut self,
        node: &TypedNode,
        axis: usize,
        in_shapes: &[Vec<usize>],
        out_shape: &[usize],
    ) -> Result<(), Reason> {
        let mut sources = Vec::new();
        for (k, &input) in node.inputs.iter().enumerate() {
            sources.push((self.range(input)?, strides(&in_shapes[k])));
        }
        let mut from = Vec::with_capacity(out_shape.iter().product());
        for_each_index(out_shape, |index| {
            let mut along = index[axis];
            for (k, (range, st)) in sources.iter().enumerate() {
                if along < in_shapes[k][axis] {
                    let p: usize = index
                        .iter()
                        .enumerate()
                        .map(|(a, &i)| if a == axis { along } else { i } * st[a])
                        .sum();
                    from.push(position(range.start + p));
                    break;
                }
                along -= in_shapes[k][axis];
            }
        });
        self.gather(OutletId::new(node.id, 0), from)
    }

    /// An axis move permutes the multi-index (a gather); inserting,
    /// removing or reshaping axes keeps the elements in order (an alias).
    pub(crate) fn axis_op(
        &mut self,
        node: &TypedNode,
        axis_op: &AxisOp,
        in_shape: &[usize],
        out_shape: &[usize],
    ) -> Result<(), Reason> {
        let out0 = OutletId::new(node.id, 0);
        let src = self.range(node.inputs[0])?;
        match axis_op {
            AxisOp::Add(_) | AxisOp::Rm(_) | AxisOp::Reshape(..) => {
                self.define(out0, src);
                Ok(())
            }
            AxisOp::Move(from_axis, to_axis) => {
                let st = strides(in_shape);
                let mut from = Vec::with_capacity(out_shape.iter().product());
                for_each_index(out_shape, |index| {
                    let mut input_index = index.to_vec();
                    let moved = input_index.remove(*to_axis);
                    input_index.insert(*from_axis, moved);
                    let p: usize = input_index.iter().zip(&st).map(|(i, s)| i * s).sum();
                    from.push(position(src.start + p));
                });
                self.gather(out0, from)
            }
        }
    }

    fn gather(&mut self, outlet: OutletId, from: Vec<u32>) -> Result<(), Reason> {
        let out = self.allocate(from.len())?;
        self.program.push(Instr::Gather {
            from,
            out: out.clone(),
        });
        self.define(outlet, out);
        Ok(())
    }
}
