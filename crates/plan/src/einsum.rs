//! Lowering an einsum of two tensors: a packed matrix-vector product when
//! one operand is constant and the other a vector, else a table of index
//! pairs.

use std::collections::HashMap;

use tract_core::ops::einsum::EinSum;
use tract_core::prelude::*;

use crate::error::UnsupportedReason as Reason;
use crate::index::{for_each_index, position, strides};
use crate::ir::Instr;
use crate::kernel::PackedMatrix;
use crate::lower::{Compiler, f32_data};

/// Largest `outputs x summed` product an einsum of two variables may have
/// (it runs from a table of index pairs, one entry per product).
const MAX_PAIRS: usize = 1 << 16;

impl Compiler {
    pub(crate) fn einsum(
        &mut self,
        node: &TypedNode,
        einsum: &EinSum,
        in_shapes: &[Vec<usize>],
        out_shape: &[usize],
    ) -> Result<(), Reason> {
        let expr = || einsum.axes.to_string();
        let (inputs, outputs) = einsum.axes.to_strs();
        if inputs.len() != 2 || outputs.len() != 1 || node.inputs.len() != 2 {
            return Err(Reason::EinsumArity { expr: expr() });
        }
        let letters: Vec<Vec<char>> = inputs.iter().map(|s| s.chars().collect()).collect();
        let out_letters: Vec<char> = outputs[0].chars().collect();
        for (k, l) in letters.iter().enumerate() {
            if l.len() != in_shapes[k].len() {
                return Err(Reason::EinsumRank {
                    expr: expr(),
                    operand: if k == 0 { "input 0" } else { "input 1" },
                });
            }
        }
        if out_letters.len() != out_shape.len() {
            return Err(Reason::EinsumRank {
                expr: expr(),
                operand: "output",
            });
        }
        // The size of every axis: the output's, else the largest input's.
        let mut size: HashMap<char, usize> = HashMap::new();
        for (&c, &d) in out_letters.iter().zip(out_shape) {
            size.insert(c, d);
        }
        let mut summed: Vec<char> = Vec::new();
        for (k, l) in letters.iter().enumerate() {
            for (&c, &d) in l.iter().zip(&in_shapes[k]) {
                if !out_letters.contains(&c) && !summed.contains(&c) {
                    summed.push(c);
                }
                let e = size.entry(c).or_insert(d);
                if *e != d && d != 1 {
                    if *e == 1 && !out_letters.contains(&c) {
                        *e = d;
                    } else {
                        return Err(Reason::EinsumAxisSizes {
                            expr: expr(),
                            axis: c,
                            first: *e,
                            second: d,
                        });
                    }
                }
            }
        }
        let summed_shape: Vec<usize> = summed.iter().map(|c| size[c]).collect();
        let n_out: usize = out_shape.iter().product();
        let n_sum: usize = summed_shape.iter().product();
        // Position in input `k` of (output index, summed index).
        let input_strides = [strides(&in_shapes[0]), strides(&in_shapes[1])];
        let position_in = |k: usize, o: &[usize], s: &[usize]| -> usize {
            let st = &input_strides[k];
            letters[k]
                .iter()
                .enumerate()
                .map(|(axis, c)| {
                    if in_shapes[k][axis] == 1 {
                        return 0;
                    }
                    let i = match out_letters.iter().position(|x| x == c) {
                        Some(p) => o[p],
                        None => s[summed.iter().position(|x| x == c).unwrap_or(0)],
                    };
                    i * st[axis]
                })
                .sum()
        };
        // Which input, if any, is constant and leaves the other a vector
        // indexed by the summed axes only.
        let konst = |k: usize| self.value(node.inputs[k]).map(|v| v.konst.clone());
        let vector_of_summed = |k: usize| {
            letters[k]
                .iter()
                .zip(&in_shapes[k])
                .all(|(c, &d)| d == 1 || summed.contains(c))
        };
        let mut matvec_of = None;
        for (w, v) in [(1, 0), (0, 1)] {
            if let Some(weights) = konst(w)?
                && konst(v)?.is_none()
                && vector_of_summed(v)
            {
                matvec_of = Some((w, v, weights));
                break;
            }
        }
        if let Some((w, v, weights)) = matvec_of {
            let weights = f32_data(&weights)?;
            let mut out_indices = Vec::with_capacity(n_out);
            for_each_index(out_shape, |o| out_indices.push(o.to_vec()));
            let mut sum_indices = Vec::with_capacity(n_sum);
            for_each_index(&summed_shape, |s| sum_indices.push(s.to_vec()));
            let zero_out = vec![0; out_shape.len()];
            let src = self.range(node.inputs[v])?;
            let gathered: Vec<usize> = sum_indices
                .iter()
                .map(|s| position_in(v, &zero_out, s))
                .collect();
            let x = if gathered.iter().enumerate().all(|(i, &p)| i == p) && src.len() == n_sum {
                src
            } else {
                let from = gathered.iter().map(|&p| position(src.start + p)).collect();
                let x = self.allocate(n_sum)?;
                self.program.push(Instr::Gather {
                    from,
                    out: x.clone(),
                });
                x
            };
            let w = PackedMatrix::pack(n_out, n_sum, self.lanes, |r, c| {
                weights[position_in(w, &out_indices[r], &sum_indices[c])]
            });
            let out = self.allocate(n_out)?;
            self.program.push(Instr::MatVec {
                w,
                x,
                out: out.clone(),
            });
            self.define(OutletId::new(node.id, 0), out);
            return Ok(());
        }
        if n_out.saturating_mul(n_sum.max(1)) > MAX_PAIRS {
            return Err(Reason::EinsumTooLarge {
                expr: expr(),
                products: n_out.saturating_mul(n_sum.max(1)),
            });
        }
        let a = self.range(node.inputs[0])?;
        let b = self.range(node.inputs[1])?;
        let mut pairs = Vec::with_capacity(n_out * n_sum);
        let mut o_flat = 0u32;
        for_each_index(out_shape, |o| {
            for_each_index(&summed_shape, |s| {
                pairs.push((
                    o_flat,
                    position(a.start + position_in(0, o, s)),
                    position(b.start + position_in(1, o, s)),
                ));
            });
            o_flat += 1;
        });
        let out = self.allocate(n_out)?;
        self.program.push(Instr::Pairs {
            pairs,
            out: out.clone(),
        });
        self.define(OutletId::new(node.id, 0), out);
        Ok(())
    }
}
