//! tactile-plan: a batch-1 executor for a decluttered tract graph whose
//! tensors all have static shapes.
//!
//! # What it computes
//!
//! A [`StaticPlan`] evaluates the same function as tract's plan of the same
//! `TypedModel`, node by node in tract's evaluation order, on `f32`
//! tensors in row-major order:
//!
//! - element-wise `a ∘ b` for `∘ ∈ {+, −, ×, ÷, max, min}` under numpy
//!   broadcasting (operands of equal rank, size-1 axes repeated);
//! - slices `y[…, i, …] = x[…, start + i, …]`, concatenations along an
//!   axis, axis moves (a permutation of the multi-index), and axis
//!   insertions, removals and reshapes (the same elements in the same order);
//! - an einsum of two operands into one, `y[o] = Σ_s a[o, s] · b[o, s]`
//!   over the summed axes `s`, with size-1 axes broadcast. When one operand
//!   `W` is constant and the other `x` depends only on the summed axes
//!   (every matrix product of a batch-1 network), this is the
//!   matrix-vector product `y = W x` with `W` of `|o| × |s|`;
//! - tract's fused LSTM cell epilogue on one row: from the pre-activations
//!   `[i, o, f, g]` (each of `hidden` values) and the previous cell `c`,
//!   `c' = σ(f) c + σ(i) tanh(g)` and `h' = σ(o) tanh(c')`, with tract's
//!   own vectorised `σ` and `tanh` kernels, so its numbers are tract's.
//!
//! # Why it is written by hand
//!
//! tract's `SimplePlan` pays a fixed cost per node on every run: an
//! `Arc<Tensor>` per output, its value table, shape geometry, and for every
//! matrix product a repacking of the activation for its kernels. On the
//! project's 2-core VM that is about 0.5 µs per node; the shipped FC
//! network optimises to 109 nodes and takes about 60 µs at batch 1 where
//! its 138 k multiply-adds need a few microseconds. The plan runs the graph
//! tract has parsed, typed and decluttered, with everything that depends
//! only on shapes done once at [`StaticPlan::compile`]; a run allocates
//! nothing. `docs/plan.md` has the latency budget this serves and the
//! figures.
//!
//! # Arena layout
//!
//! Every value gets a fixed range of one `f32` arena, allocated in
//! evaluation order, so an instruction's output always lies after all of
//! its operands: the arena is split there, with no copies and no `unsafe`.
//! Inputs are ranges the caller writes ([`StaticState::input_mut`]);
//! constants are placed in the arena's initial contents the first time an
//! instruction reads them; reshapes alias their input; slices,
//! concatenations and axis moves are gathers through index tables computed
//! at compile time; broadcasting binary operators read through index tables
//! too (or run contiguous loops when the shapes agree or one side is a
//! scalar). A [`StaticPlan`] is immutable and shared; each stream owns a
//! [`StaticState`] (its arena).
//!
//! # The kernel's blocking
//!
//! `W` of a matrix-vector product is packed once into blocks of up to 4
//! SIMD vectors of rows (`4 × lanes`; 64 rows with AVX-512), each block
//! stored column by column, the last one zero-padded to a whole vector.
//! The kernel keeps two sets of accumulators per block in registers (even
//! and odd columns: independent multiply-add chains), streams `W` once in
//! memory order and broadcasts each `x[k]`. The kernels are compiled for
//! the widest instruction set `pulp` detects ([`SimdLevel::detected`]),
//! or for one chosen with [`StaticPlan::compile_at`]. An einsum of two
//! variables (no constant operand) runs from a table of index pairs of at
//! most 65 536 products.
//!
//! # What is refused
//!
//! Any other operator, a quantised operator, a non-`f32` tensor, a symbolic
//! shape or slice start, an LSTM cell over more than one row, an einsum of
//! more than two operands or a too large einsum of two variables: compiling
//! stops with [`Unsupported`], naming the node and the [`UnsupportedReason`],
//! and the caller keeps the graph on tract's plan. Operators are recognised
//! by their type, never by their name.
//!
//! # tract's runtime interface
//!
//! [`StaticRuntime`] implements tract's `Runtime`, so code written against
//! tract's runtimes runs the plan; the hot path stays on
//! [`StaticState`], which that interface cannot express without allocating
//! per run.
//!
//! # Example
//!
//! ```
//! use std::sync::Arc;
//! use tactile_plan::StaticPlan;
//! use tract_core::ops::einsum::EinSum;
//! use tract_core::ops::math;
//! use tract_core::prelude::*;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // y = W x + b, W of 2 x 3.
//! let mut model = TypedModel::default();
//! let x = model.add_source("x", f32::fact([3]))?;
//! let w = model.add_const("w", tensor2(&[[1f32, 2.0, 3.0], [0.0, 1.0, 0.0]]))?;
//! let b = model.add_const("b", tensor1(&[0.5f32, -1.0]))?;
//! let wx = model.wire_node("wx", EinSum::new("nk,k->n".parse()?, f32::datum_type()), &[w, x])?;
//! let y = model.wire_node("y", math::add(), &[wx[0], b])?;
//! model.select_output_outlets(&y)?;
//!
//! let plan = Arc::new(StaticPlan::compile(&model)?);
//! let mut state = plan.spawn();
//! state.input_mut(0).copy_from_slice(&[1.0, 1.0, 1.0]);
//! state.run()?;
//! assert_eq!(state.output(0), [6.5, 0.0]);
//! # Ok(())
//! # }
//! ```
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod einsum;
mod error;
mod exec;
mod gather;
mod index;
mod ir;
mod kernel;
mod lower;
mod runtime;
mod simd;

pub use error::{RunError, Unsupported, UnsupportedReason};
pub use exec::StaticState;
pub use ir::StaticPlan;
pub use runtime::StaticRuntime;
pub use simd::SimdLevel;
