//! Running a compiled program on a state's arena.

use std::sync::Arc;

use crate::error::{RunError, tract_message};
use crate::ir::{BinaryLayout, BinaryOp, Instr, StaticPlan};
use crate::kernel::matvec;

/// The arena of one running instance of a [`StaticPlan`]: one per stream,
/// reused for every run.
#[derive(Debug, Clone)]
pub struct StaticState {
    pub(crate) plan: Arc<StaticPlan>,
    arena: Vec<f32>,
}

impl StaticPlan {
    /// A fresh instance with its own arena.
    pub fn spawn(self: &Arc<Self>) -> StaticState {
        StaticState {
            plan: Arc::clone(self),
            arena: self.init.clone(),
        }
    }
}

impl StaticState {
    /// The plan this state runs.
    pub fn plan(&self) -> &Arc<StaticPlan> {
        &self.plan
    }

    /// The buffer of model input `i` (row-major, [`StaticPlan::input_shape`]),
    /// to be filled before [`StaticState::run`].
    ///
    /// # Panics
    /// If `i >= self.plan().input_count()`.
    pub fn input_mut(&mut self, i: usize) -> &mut [f32] {
        let range = self.plan.inputs[i].clone();
        &mut self.arena[range]
    }

    /// Model output `i` of the last run (row-major, [`StaticPlan::output_shape`]).
    ///
    /// # Panics
    /// If `i >= self.plan().output_count()`.
    pub fn output(&self, i: usize) -> &[f32] {
        &self.arena[self.plan.outputs[i].clone()]
    }

    /// Runs the program once on the current inputs. Allocates nothing.
    ///
    /// # Errors
    /// [`RunError::Activation`] when tract's activation kernel fails in an
    /// LSTM cell.
    pub fn run(&mut self) -> Result<(), RunError> {
        let plan = &*self.plan;
        plan.arch.dispatch(Program {
            plan,
            arena: &mut self.arena,
        })
    }
}

/// One run of the program as a `pulp` kernel: `with_simd` is instantiated
/// inside a function compiled for the plan's instruction set, and
/// everything it calls on the hot path is `inline(always)`, so the loops
/// vectorise at that width.
struct Program<'a> {
    plan: &'a StaticPlan,
    arena: &'a mut [f32],
}

impl pulp::WithSimd for Program<'_> {
    type Output = Result<(), RunError>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> Self::Output {
        run_program(simd, self.plan, self.arena)
    }
}

#[inline(always)]
fn run_program<S: pulp::Simd>(
    simd: S,
    plan: &StaticPlan,
    arena: &mut [f32],
) -> Result<(), RunError> {
    for instr in &plan.program {
        match instr {
            Instr::Binary { op, layout, out } => {
                let (before, after) = arena.split_at_mut(out.start);
                let out = &mut after[..out.len()];
                match op {
                    BinaryOp::Add => binary(layout, before, out, |a, b| a + b),
                    BinaryOp::Sub => binary(layout, before, out, |a, b| a - b),
                    BinaryOp::Mul => binary(layout, before, out, |a, b| a * b),
                    BinaryOp::Div => binary(layout, before, out, |a, b| a / b),
                    BinaryOp::Max => binary(layout, before, out, f32::max),
                    BinaryOp::Min => binary(layout, before, out, f32::min),
                }
            }
            Instr::Gather { from, out } => {
                let (before, after) = arena.split_at_mut(out.start);
                for (o, &i) in after[..out.len()].iter_mut().zip(from) {
                    *o = before[i as usize];
                }
            }
            Instr::MatVec { w, x, out } => {
                let (before, after) = arena.split_at_mut(out.start);
                matvec(simd, w, &before[x.clone()], &mut after[..out.len()]);
            }
            Instr::Pairs { pairs, out } => {
                let (before, after) = arena.split_at_mut(out.start);
                let out = &mut after[..out.len()];
                out.fill(0.0);
                for &(o, a, b) in pairs {
                    out[o as usize] += before[a as usize] * before[b as usize];
                }
            }
            Instr::LstmCell {
                node,
                hidden,
                preact,
                c_prev,
                work,
                h,
                c,
            } => {
                let hd = *hidden;
                let (before, after) = arena.split_at_mut(work.start);
                let (gates, rest) = after.split_at_mut(work.len());
                let (hs, rest) = rest[h.start - work.end..].split_at_mut(h.len());
                let cs = &mut rest[c.start - h.end..][..c.len()];
                gates.copy_from_slice(&before[preact.clone()]);
                let cp = &before[c_prev.clone()];
                let failed = |e: tract_core::prelude::TractError| RunError::Activation {
                    node: node.clone(),
                    message: tract_message(&e),
                };
                plan.sigmoid.run(&mut gates[..3 * hd]).map_err(failed)?;
                plan.tanh.run(&mut gates[3 * hd..]).map_err(failed)?;
                let (i_gate, rest) = gates.split_at(hd);
                let (o_gate, rest) = rest.split_at(hd);
                let (f_gate, g_gate) = rest.split_at(hd);
                for j in 0..hd {
                    cs[j] = f_gate[j] * cp[j] + i_gate[j] * g_gate[j];
                }
                hs.copy_from_slice(cs);
                plan.tanh.run(hs).map_err(failed)?;
                for (hj, oj) in hs.iter_mut().zip(o_gate) {
                    *hj *= oj;
                }
            }
        }
    }
    Ok(())
}

#[inline(always)]
fn binary(layout: &BinaryLayout, src: &[f32], out: &mut [f32], f: impl Fn(f32, f32) -> f32) {
    let n = out.len();
    match layout {
        BinaryLayout::Dense(a, b) => {
            for ((o, &x), &y) in out.iter_mut().zip(&src[*a..a + n]).zip(&src[*b..b + n]) {
                *o = f(x, y);
            }
        }
        BinaryLayout::DenseScalar(a, b) => {
            let y = src[*b];
            for (o, &x) in out.iter_mut().zip(&src[*a..a + n]) {
                *o = f(x, y);
            }
        }
        BinaryLayout::ScalarDense(a, b) => {
            let x = src[*a];
            for (o, &y) in out.iter_mut().zip(&src[*b..b + n]) {
                *o = f(x, y);
            }
        }
        BinaryLayout::Indexed(ia, ib) => {
            for ((o, &i), &j) in out.iter_mut().zip(ia).zip(ib) {
                *o = f(src[i as usize], src[j as usize]);
            }
        }
    }
}
