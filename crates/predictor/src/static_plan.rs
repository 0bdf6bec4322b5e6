//! A batch-1 executor for a decluttered tract graph whose tensors all have
//! static shapes.
//!
//! **Why this is written by hand.** tract's `SimplePlan` pays a fixed cost
//! per node on every run: an `Arc<Tensor>` per output, its value table,
//! shape geometry, and for every matrix product a repacking of the
//! activation for its kernels. Measured on the 2-core VM of this project,
//! that is about 0.5 µs per node; the shipped FC network optimises to 109
//! nodes and takes 66 µs at batch 1 where its 138 k multiply-adds need a
//! few microseconds. No crate runs a fixed-shape ONNX graph without that
//! per-node machinery (tract's plan is the executor of the engine the
//! design names), so this module runs the graph tract has parsed, typed and
//! decluttered, with everything that depends only on shapes done once:
//!
//! - every value gets a fixed range of one `f32` arena, allocated in
//!   evaluation order, so an instruction's output always lies after all of
//!   its operands (the arena is split there, no copies, no `unsafe`);
//! - reshapes alias their input; slices, concatenations and axis moves are
//!   gathers through index tables computed at load;
//! - element-wise binary operators broadcast through precomputed tables
//!   (or contiguous loops when shapes agree or one side is a scalar);
//! - an einsum with a constant operand whose variable operand is a vector
//!   after broadcasting (every matrix product of a batch-1 network) becomes
//!   a matrix-vector product `y = W x` with `W` packed once into blocks of
//!   up to [`ACCUMULATORS`] SIMD vectors of rows, stored column by column,
//!   so the kernel keeps two sets of accumulators in registers (even and
//!   odd columns: independent multiply-add chains) and streams `W` once;
//!   small einsums of two variables run from a table of index pairs;
//! - tract's fused LSTM cell epilogue is evaluated with tract's own
//!   vectorised sigmoid and tanh kernels, so its numbers are tract's.
//!
//! A graph with any other operator, a non-`f32` tensor or a symbolic shape
//! is refused at [`StaticPlan::compile`] with the node it stopped at, and
//! the network stays on tract's plan. The kernels are compiled for the
//! widest SIMD level `pulp` detects at run time.

use std::collections::HashMap;
use std::fmt;
use std::ops::Range;
use std::sync::Arc;

use tract_onnx::prelude::*;
use tract_onnx::tract_core::ops::array::{Slice, TypedConcat};
use tract_onnx::tract_core::ops::binary::TypedBinOp;
use tract_onnx::tract_core::ops::change_axes::AxisOp;
use tract_onnx::tract_core::ops::einsum::EinSum;
use tract_onnx::tract_core::ops::konst::Const;
use tract_onnx::tract_core::ops::lstm_cell::LstmEpilogue;
use tract_onnx::tract_core::ops::source::TypedSource;
use tract_onnx::tract_core::tract_linalg::element_wise::ElementWise;
use tract_onnx::tract_core::tract_linalg::routines::Func;

/// SIMD vectors of accumulators per column set in the matrix-vector
/// kernel: a packed block of `W` has `ACCUMULATORS x lanes` rows.
const ACCUMULATORS: usize = 4;

/// Most rows a block can have (AVX-512: 16 lanes).
const MAX_BLOCK: usize = ACCUMULATORS * 16;

/// Largest `outputs x summed` product an einsum of two variables may have
/// (it runs from a table of index pairs, one entry per product).
const MAX_PAIRS: usize = 1 << 16;

/// Why a graph cannot run on the static plan: the node and the reason.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unsupported {
    /// Name of the node compilation stopped at (empty for the graph's interface).
    pub node: String,
    /// What is not supported there.
    pub reason: String,
}

impl fmt::Display for Unsupported {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.node.is_empty() {
            write!(f, "{}", self.reason)
        } else {
            write!(f, "node {:?}: {}", self.node, self.reason)
        }
    }
}

/// `W` of a matrix-vector product, `rows x cols`, packed in blocks of rows
/// stored column after column (`[col][row in block]`), so the kernel reads
/// `W` once, in order. Blocks have [`ACCUMULATORS`] vectors of rows, the
/// last one as few as cover the remaining rows (zero-padded to a vector).
struct PackedMatrix {
    cols: usize,
    blocks: Vec<PackedBlock>,
    values: Vec<f32>,
}

struct PackedBlock {
    /// First row of `W` in the block.
    row: usize,
    /// Rows of `W` it holds (the rest of its vectors is padding).
    rows: usize,
    /// SIMD vectors per column, 1 to [`ACCUMULATORS`].
    vectors: usize,
    /// Where its columns start in `values`.
    offset: usize,
}

impl PackedMatrix {
    fn pack(rows: usize, cols: usize, lanes: usize, at: impl Fn(usize, usize) -> f32) -> Self {
        let mut blocks = Vec::new();
        let mut values = Vec::new();
        let mut row = 0;
        while row < rows {
            let vectors = (rows - row).div_ceil(lanes).min(ACCUMULATORS);
            let height = vectors * lanes;
            let n = height.min(rows - row);
            let offset = values.len();
            for col in 0..cols {
                for lane in 0..height {
                    values.push(if lane < n { at(row + lane, col) } else { 0.0 });
                }
            }
            blocks.push(PackedBlock {
                row,
                rows: n,
                vectors,
                offset,
            });
            row += n;
        }
        PackedMatrix {
            cols,
            blocks,
            values,
        }
    }
}

/// Lanes of an `f32` SIMD vector on the instruction set `pulp` picked.
struct Lanes;

impl pulp::WithSimd for Lanes {
    type Output = usize;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> usize {
        S::F32_LANES
    }
}

/// `y = W x`, block by block.
#[inline(always)]
fn matvec<S: pulp::Simd>(simd: S, w: &PackedMatrix, x: &[f32], y: &mut [f32]) {
    for block in &w.blocks {
        let packed = &w.values[block.offset..block.offset + w.cols * block.vectors * S::F32_LANES];
        let out = &mut y[block.row..block.row + block.rows];
        match block.vectors {
            1 => matvec_block::<S, 1>(simd, packed, x, out),
            2 => matvec_block::<S, 2>(simd, packed, x, out),
            3 => matvec_block::<S, 3>(simd, packed, x, out),
            _ => matvec_block::<S, ACCUMULATORS>(simd, packed, x, out),
        }
    }
}

/// One block of `N` vectors of rows: two sets of `N` accumulators (even
/// and odd columns) stay in registers, so the multiply-adds form `2N`
/// independent chains and `W` streams through once.
#[inline(always)]
fn matvec_block<S: pulp::Simd, const N: usize>(
    simd: S,
    packed: &[f32],
    x: &[f32],
    out: &mut [f32],
) {
    let zero = simd.splat_f32s(0.0);
    let (columns, _) = S::as_simd_f32s(packed);
    let mut even = [zero; N];
    let mut odd = [zero; N];
    let mut pairs = columns.chunks_exact(2 * N);
    let mut xs = x.chunks_exact(2);
    for (w, xk) in pairs.by_ref().zip(xs.by_ref()) {
        let (x0, x1) = (simd.splat_f32s(xk[0]), simd.splat_f32s(xk[1]));
        for i in 0..N {
            even[i] = simd.mul_add_e_f32s(w[i], x0, even[i]);
            odd[i] = simd.mul_add_e_f32s(w[N + i], x1, odd[i]);
        }
    }
    if let (Some(&xk), w) = (xs.remainder().first(), pairs.remainder()) {
        let x0 = simd.splat_f32s(xk);
        for i in 0..N {
            even[i] = simd.mul_add_e_f32s(w[i], x0, even[i]);
        }
    }
    let mut sums = [0.0f32; MAX_BLOCK];
    let (vectors, _) = S::as_mut_simd_f32s(&mut sums[..N * S::F32_LANES]);
    for i in 0..N {
        vectors[i] = simd.add_f32s(even[i], odd[i]);
    }
    out.copy_from_slice(&sums[..out.len()]);
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BinaryOp {
    Add,
    Sub,
    Mul,
    Div,
    Max,
    Min,
}

impl BinaryOp {
    fn from_name(name: &str) -> Option<BinaryOp> {
        Some(match name {
            "Add" => BinaryOp::Add,
            "Sub" => BinaryOp::Sub,
            "Mul" => BinaryOp::Mul,
            "Div" => BinaryOp::Div,
            "Max" => BinaryOp::Max,
            "Min" => BinaryOp::Min,
            _ => return None,
        })
    }
}

/// Where a binary operator reads its two operands (arena positions).
enum BinaryLayout {
    /// Both as long as the output, contiguous.
    Dense(usize, usize),
    /// `a` contiguous, `b` one value.
    DenseScalar(usize, usize),
    /// `a` one value, `b` contiguous.
    ScalarDense(usize, usize),
    /// Broadcast: the positions of `a` and `b` for each output element.
    Indexed(Vec<u32>, Vec<u32>),
}

enum Instr {
    Binary {
        op: BinaryOp,
        layout: BinaryLayout,
        out: Range<usize>,
    },
    /// `arena[out.start + i] = arena[from[i]]`.
    Gather { from: Vec<u32>, out: Range<usize> },
    /// `arena[out] = W arena[x]`.
    MatVec {
        w: PackedMatrix,
        x: Range<usize>,
        out: Range<usize>,
    },
    /// `arena[out.start + o] = Σ arena[a] · arena[b]` over the pairs of `o`;
    /// `pairs` is sorted by output.
    Pairs {
        pairs: Vec<(u32, u32, u32)>,
        out: Range<usize>,
    },
    /// tract's `LstmEpilogue`: gates `[i, o, f, c]` from `preact`, previous
    /// cell `c_prev`; `work` (4 x hidden) holds the activated gates.
    LstmCell {
        hidden: usize,
        preact: Range<usize>,
        c_prev: Range<usize>,
        work: Range<usize>,
        h: Range<usize>,
        c: Range<usize>,
    },
}

/// A compiled graph: its program, the arena's initial contents (zeros and
/// the constants the program reads from it) and where inputs and outputs live.
pub struct StaticPlan {
    program: Vec<Instr>,
    init: Vec<f32>,
    inputs: Vec<Range<usize>>,
    outputs: Vec<Range<usize>>,
    sigmoid: Box<dyn ElementWise<f32>>,
    tanh: Box<dyn ElementWise<f32>>,
    arch: pulp::Arch,
}

impl fmt::Debug for StaticPlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("StaticPlan")
            .field("instructions", &self.program.len())
            .field("arena", &self.init.len())
            .field("inputs", &self.inputs)
            .field("outputs", &self.outputs)
            .finish_non_exhaustive()
    }
}

/// The arena of one running instance of a [`StaticPlan`].
#[derive(Debug)]
pub struct StaticState {
    plan: Arc<StaticPlan>,
    arena: Vec<f32>,
}

impl StaticState {
    /// The buffer of model input `i`, to be filled before [`StaticState::run`].
    pub fn input_mut(&mut self, i: usize) -> &mut [f32] {
        let range = self.plan.inputs[i].clone();
        &mut self.arena[range]
    }

    /// Model output `i` of the last run.
    pub fn output(&self, i: usize) -> &[f32] {
        &self.arena[self.plan.outputs[i].clone()]
    }

    /// Runs the program once on the current inputs.
    pub fn run(&mut self) -> Result<(), String> {
        let plan = &*self.plan;
        plan.arch.dispatch(Program {
            plan,
            arena: &mut self.arena,
        })
    }
}

/// One run of the program as a `pulp` kernel: `with_simd` is instantiated
/// inside a function compiled for the detected instruction set, and
/// everything it calls on the hot path is `inline(always)`, so the loops
/// vectorise at that width.
struct Program<'a> {
    plan: &'a StaticPlan,
    arena: &'a mut [f32],
}

impl pulp::WithSimd for Program<'_> {
    type Output = Result<(), String>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> Self::Output {
        run_program(simd, self.plan, self.arena)
    }
}

#[inline(always)]
fn run_program<S: pulp::Simd>(simd: S, plan: &StaticPlan, arena: &mut [f32]) -> Result<(), String> {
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
                let message = |e: TractError| format!("LSTM cell activation: {e}");
                plan.sigmoid.run(&mut gates[..3 * hd]).map_err(message)?;
                plan.tanh.run(&mut gates[3 * hd..]).map_err(message)?;
                let (i_gate, rest) = gates.split_at(hd);
                let (o_gate, rest) = rest.split_at(hd);
                let (f_gate, g_gate) = rest.split_at(hd);
                for j in 0..hd {
                    cs[j] = f_gate[j] * cp[j] + i_gate[j] * g_gate[j];
                }
                hs.copy_from_slice(cs);
                plan.tanh.run(hs).map_err(message)?;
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

/// A value of the graph during compilation.
#[derive(Clone)]
struct Value {
    /// Where it lives in the arena; `None` for a constant not read from the
    /// arena yet.
    range: Option<Range<usize>>,
    konst: Option<Arc<Tensor>>,
}

/// Row-major strides of `shape`.
fn strides(shape: &[usize]) -> Vec<usize> {
    let mut s = vec![1; shape.len()];
    for i in (0..shape.len().saturating_sub(1)).rev() {
        s[i] = s[i + 1] * shape[i + 1];
    }
    s
}

/// Calls `f` with every multi-index of `shape`, in row-major order.
fn for_each_index(shape: &[usize], mut f: impl FnMut(&[usize])) {
    if shape.contains(&0) {
        return;
    }
    let mut index = vec![0; shape.len()];
    loop {
        f(&index);
        let mut axis = shape.len();
        loop {
            if axis == 0 {
                return;
            }
            axis -= 1;
            index[axis] += 1;
            if index[axis] < shape[axis] {
                break;
            }
            index[axis] = 0;
        }
    }
}

/// Flat position in `shape` of the output index `index` under numpy
/// broadcasting (shapes aligned at the right, size-1 axes repeated).
fn broadcast_position(index: &[usize], shape: &[usize]) -> usize {
    let offset = index.len() - shape.len();
    let st = strides(shape);
    shape
        .iter()
        .enumerate()
        .map(|(axis, &dim)| {
            if dim == 1 {
                0
            } else {
                index[offset + axis] * st[axis]
            }
        })
        .sum()
}

struct Compiler {
    /// Lanes of the SIMD vectors the kernels run on.
    lanes: usize,
    values: HashMap<OutletId, Value>,
    init: Vec<f32>,
    program: Vec<Instr>,
}

fn position(p: usize) -> u32 {
    // Arenas are far below 4 G values (checked in `allocate`).
    p as u32
}

impl Compiler {
    fn allocate(&mut self, len: usize) -> Result<Range<usize>, String> {
        let start = self.init.len();
        if start + len > u32::MAX as usize {
            return Err("the graph's values exceed 4 G floats".into());
        }
        self.init.resize(start + len, 0.0);
        Ok(start..start + len)
    }

    fn value(&self, outlet: OutletId) -> Result<&Value, String> {
        self.values
            .get(&outlet)
            .ok_or_else(|| format!("input {outlet:?} was not compiled"))
    }

    /// The arena range of `outlet`, placing a constant there on first use.
    fn range(&mut self, outlet: OutletId) -> Result<Range<usize>, String> {
        let value = self.value(outlet)?.clone();
        if let Some(range) = value.range {
            return Ok(range);
        }
        let tensor = value.konst.ok_or("value without a range")?;
        let data = f32_data(&tensor)?;
        let range = self.allocate(data.len())?;
        self.init[range.clone()].copy_from_slice(data);
        if let Some(v) = self.values.get_mut(&outlet) {
            v.range = Some(range.clone());
        }
        Ok(range)
    }

    fn define(&mut self, outlet: OutletId, range: Range<usize>) {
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
    ) -> Result<(), String> {
        let op = node.op();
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
            let kind = BinaryOp::from_name(bin.0.name())
                .ok_or_else(|| format!("binary operator {} is not supported", bin.0.name()))?;
            if bin.1.is_some() {
                return Err("a quantised binary operator is not supported".into());
            }
            let a = self.range(node.inputs[0])?;
            let b = self.range(node.inputs[1])?;
            let out_shape = &out_shapes[0];
            let n = out_len(0);
            let layout = if a.len() == n && b.len() == n && in_shapes[0] == in_shapes[1] {
                BinaryLayout::Dense(a.start, b.start)
            } else if a.len() == n && b.len() == 1 && in_shapes[0] == *out_shape {
                BinaryLayout::DenseScalar(a.start, b.start)
            } else if a.len() == 1 && b.len() == n && in_shapes[1] == *out_shape {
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
                op: kind,
                layout,
                out: out.clone(),
            });
            self.define(out0, out);
        } else if let Some(slice) = node.op_as::<Slice>() {
            let start = slice
                .start
                .as_i64()
                .and_then(|s| usize::try_from(s).ok())
                .ok_or("a symbolic slice start is not supported")?;
            let src = self.range(node.inputs[0])?;
            let st = strides(&in_shapes[0]);
            let mut from = Vec::with_capacity(out_len(0));
            for_each_index(&out_shapes[0], |index| {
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
            self.gather(out0, from)?;
        } else if let Some(concat) = node.op_as::<TypedConcat>() {
            let mut sources = Vec::new();
            for (k, &input) in node.inputs.iter().enumerate() {
                sources.push((self.range(input)?, strides(&in_shapes[k])));
            }
            let axis = concat.axis;
            let mut from = Vec::with_capacity(out_len(0));
            for_each_index(&out_shapes[0], |index| {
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
            self.gather(out0, from)?;
        } else if let Some(axis_op) = node.op_as::<AxisOp>() {
            let src = self.range(node.inputs[0])?;
            match axis_op {
                AxisOp::Add(_) | AxisOp::Rm(_) | AxisOp::Reshape(..) => {
                    // Same elements in the same order: an alias.
                    self.define(out0, src);
                }
                AxisOp::Move(from_axis, to_axis) => {
                    let st = strides(&in_shapes[0]);
                    let mut from = Vec::with_capacity(out_len(0));
                    for_each_index(&out_shapes[0], |index| {
                        let mut input_index = index.to_vec();
                        let moved = input_index.remove(*to_axis);
                        input_index.insert(*from_axis, moved);
                        let p: usize = input_index.iter().zip(&st).map(|(i, s)| i * s).sum();
                        from.push(position(src.start + p));
                    });
                    self.gather(out0, from)?;
                }
            }
        } else if let Some(einsum) = node.op_as::<EinSum>() {
            if einsum.q_params.is_some() || einsum.operating_dt != f32::datum_type() {
                return Err("a quantised or non-f32 einsum is not supported".into());
            }
            self.einsum(node, einsum, in_shapes, &out_shapes[0])?;
        } else if let Some(cell) = node.op_as::<LstmEpilogue>() {
            let hidden = cell.hidden;
            let preact = self.range(node.inputs[0])?;
            let c_prev = self.range(node.inputs[1])?;
            if c_prev.len() != hidden || preact.len() != 4 * hidden {
                return Err(format!(
                    "an LSTM cell over {} rows is not supported (batch 1 only)",
                    c_prev.len() / hidden.max(1)
                ));
            }
            let work = self.allocate(4 * hidden)?;
            let h = self.allocate(hidden)?;
            let c = self.allocate(hidden)?;
            self.program.push(Instr::LstmCell {
                hidden,
                preact,
                c_prev,
                work,
                h: h.clone(),
                c: c.clone(),
            });
            self.define(out0, h);
            self.define(OutletId::new(node.id, 1), c);
        } else {
            return Err(format!("operator {} is not supported", op.name()));
        }
        Ok(())
    }

    fn gather(&mut self, outlet: OutletId, from: Vec<u32>) -> Result<(), String> {
        let out = self.allocate(from.len())?;
        self.program.push(Instr::Gather {
            from,
            out: out.clone(),
        });
        self.define(outlet, out);
        Ok(())
    }

    fn einsum(
        &mut self,
        node: &TypedNode,
        einsum: &EinSum,
        in_shapes: &[Vec<usize>],
        out_shape: &[usize],
    ) -> Result<(), String> {
        let (inputs, outputs) = einsum.axes.to_strs();
        if inputs.len() != 2 || outputs.len() != 1 || node.inputs.len() != 2 {
            return Err(format!(
                "einsum {} is not a product of two tensors",
                einsum.axes
            ));
        }
        let letters: Vec<Vec<char>> = inputs.iter().map(|s| s.chars().collect()).collect();
        let out_letters: Vec<char> = outputs[0].chars().collect();
        for (k, l) in letters.iter().enumerate() {
            if l.len() != in_shapes[k].len() {
                return Err(format!(
                    "einsum {} does not match its inputs' ranks",
                    einsum.axes
                ));
            }
        }
        if out_letters.len() != out_shape.len() {
            return Err(format!(
                "einsum {} does not match its output rank",
                einsum.axes
            ));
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
                        return Err(format!(
                            "einsum {}: axis {c} has sizes {e} and {d}",
                            einsum.axes
                        ));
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
        let is_const = |k: usize| self.value(node.inputs[k]).map(|v| v.konst.is_some());
        let vector_of_summed = |k: usize| {
            letters[k]
                .iter()
                .zip(&in_shapes[k])
                .all(|(c, &d)| d == 1 || summed.contains(c))
        };
        let mut matvec_of = None;
        for (w, v) in [(1, 0), (0, 1)] {
            if is_const(w)? && !is_const(v)? && vector_of_summed(v) {
                matvec_of = Some((w, v));
                break;
            }
        }
        if let Some((w, v)) = matvec_of {
            let weights = self
                .value(node.inputs[w])?
                .konst
                .clone()
                .ok_or("no constant")?;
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
            return Err(format!(
                "einsum {} of two variables with {n_out} x {n_sum} products is too large",
                einsum.axes
            ));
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

fn f32_data(tensor: &Tensor) -> Result<&[f32], String> {
    if tensor.datum_type() != f32::datum_type() {
        return Err(format!(
            "a {:?} constant is not supported",
            tensor.datum_type()
        ));
    }
    tensor
        .as_plain_ram()
        .ok_or("a constant not in plain memory is not supported")?
        .as_slice::<f32>()
        .map_err(|e| format!("constant not readable as f32: {e}"))
}

fn concrete_shape(fact: &TypedFact) -> Result<Vec<usize>, String> {
    if fact.datum_type != f32::datum_type() {
        return Err(format!("a {:?} tensor is not supported", fact.datum_type));
    }
    fact.shape
        .as_concrete()
        .map(<[usize]>::to_vec)
        .ok_or_else(|| format!("the symbolic shape {:?} is not supported", fact.shape))
}

impl StaticPlan {
    /// Compiles a decluttered model with concrete `f32` shapes.
    pub fn compile(model: &TypedModel) -> Result<StaticPlan, Unsupported> {
        let at = |node: &str, reason: String| Unsupported {
            node: node.to_owned(),
            reason,
        };
        let arch = pulp::Arch::new();
        let lanes = arch.dispatch(Lanes);
        if lanes * ACCUMULATORS > MAX_BLOCK {
            return Err(at(
                "",
                format!("SIMD vectors of {lanes} f32 lanes are not supported"),
            ));
        }
        let mut compiler = Compiler {
            lanes,
            values: HashMap::new(),
            init: Vec::new(),
            program: Vec::new(),
        };
        let order = model.eval_order().map_err(|e| at("", e.to_string()))?;
        for id in order {
            let node = &model.nodes()[id];
            let shapes = |outlets: Vec<OutletId>| -> Result<Vec<Vec<usize>>, String> {
                outlets
                    .into_iter()
                    .map(|o| {
                        model
                            .outlet_fact(o)
                            .map_err(|e| e.to_string())
                            .and_then(concrete_shape)
                    })
                    .collect()
            };
            let in_shapes = shapes(node.inputs.clone()).map_err(|r| at(&node.name, r))?;
            let out_shapes = shapes(
                (0..node.outputs.len())
                    .map(|i| OutletId::new(id, i))
                    .collect(),
            )
            .map_err(|r| at(&node.name, r))?;
            compiler
                .compile_node(node, &in_shapes, &out_shapes)
                .map_err(|r| at(&node.name, r))?;
        }
        let ranges = |outlets: &[OutletId], compiler: &mut Compiler| {
            outlets
                .iter()
                .map(|&o| compiler.range(o).map_err(|r| at("", r)))
                .collect::<Result<Vec<_>, _>>()
        };
        let inputs = ranges(
            model.input_outlets().map_err(|e| at("", e.to_string()))?,
            &mut compiler,
        )?;
        let outputs = ranges(
            model.output_outlets().map_err(|e| at("", e.to_string()))?,
            &mut compiler,
        )?;
        let kernel = |f: Func| f.ew_f32().map_err(|e| at("", e.to_string()));
        Ok(StaticPlan {
            program: compiler.program,
            init: compiler.init,
            inputs,
            outputs,
            sigmoid: kernel(Func::Sigmoid)?,
            tanh: kernel(Func::Tanh)?,
            arch,
        })
    }

    /// A fresh instance with its own arena.
    pub fn spawn(self: &Arc<Self>) -> StaticState {
        StaticState {
            plan: Arc::clone(self),
            arena: self.init.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use tract_onnx::tract_core::ops::math;

    /// Deterministic values in [-1, 1).
    fn values(n: usize, seed: u64) -> Vec<f32> {
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                ((x >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
            })
            .collect()
    }

    fn tensor(shape: &[usize], seed: u64) -> Tensor {
        let n = shape.iter().product();
        Tensor::from_shape(shape, &values(n, seed)).unwrap()
    }

    /// Runs `model` on both executors with inputs of `shapes`; asserts the
    /// outputs agree to `1e-5` relative.
    fn assert_same_as_tract(model: &TypedModel, shapes: &[&[usize]]) {
        let plan = Arc::new(StaticPlan::compile(model).unwrap());
        let inputs: Vec<Tensor> = shapes
            .iter()
            .enumerate()
            .map(|(i, s)| tensor(s, 100 + i as u64))
            .collect();
        let reference = model
            .clone()
            .into_runnable()
            .unwrap()
            .run(inputs.iter().cloned().map(TValue::from).collect())
            .unwrap();
        let mut state = plan.spawn();
        for (i, t) in inputs.iter().enumerate() {
            state
                .input_mut(i)
                .copy_from_slice(t.as_plain_ram().unwrap().as_slice::<f32>().unwrap());
        }
        // Twice: a run leaves nothing behind that changes the next.
        for _ in 0..2 {
            state.run().unwrap();
            for (k, want) in reference.iter().enumerate() {
                let want = want
                    .as_plain_ram()
                    .unwrap()
                    .as_slice::<f32>()
                    .unwrap()
                    .to_vec();
                let got = state.output(k);
                assert_eq!(got.len(), want.len(), "output {k}");
                for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                    assert!(
                        (g - w).abs() <= 1e-5 * w.abs().max(1.0),
                        "output {k}[{i}]: {g} vs tract {w}"
                    );
                }
            }
        }
    }

    fn einsum(expr: &str) -> EinSum {
        EinSum::new(expr.parse().unwrap(), f32::datum_type())
    }

    #[test]
    fn a_dense_layer_stack_matches_tract() {
        // x (1 x 10 x 9) -> W1 (33 x 10 x 9) + b -> relu -> W2 (70 x 33), as
        // a network's first and second layers are after decluttering.
        let mut m = TypedModel::default();
        let x = m.add_source("x", f32::fact([1, 10, 9])).unwrap();
        let w1 = m.add_const("w1", tensor(&[33, 10, 9], 1)).unwrap();
        let h = m.wire_node("l1", einsum("mak,nak->n"), &[x, w1]).unwrap()[0];
        let b1 = m.add_const("b1", tensor(&[33], 2)).unwrap();
        let h = m.wire_node("bias1", math::add(), &[h, b1]).unwrap()[0];
        let zero = m.add_const("zero", tensor1(&[0.0f32])).unwrap();
        let h = m.wire_node("relu", math::max(), &[h, zero]).unwrap()[0];
        let w2 = m.add_const("w2", tensor(&[70, 33], 3)).unwrap();
        let y = m.wire_node("l2", einsum("k,nk->n"), &[h, w2]).unwrap()[0];
        m.select_output_outlets(&[y]).unwrap();
        assert_same_as_tract(&m, &[&[1, 10, 9]]);
    }

    #[test]
    fn a_constant_first_operand_and_a_permuted_vector_match_tract() {
        // W (5 x 4 x 3) contracted with x (3 x 4) read in another order:
        // the vector is gathered.
        let mut m = TypedModel::default();
        let x = m.add_source("x", f32::fact([3, 4])).unwrap();
        let w = m.add_const("w", tensor(&[5, 4, 3], 4)).unwrap();
        let y = m.wire_node("mv", einsum("nab,ba->n"), &[w, x]).unwrap()[0];
        m.select_output_outlets(&[y]).unwrap();
        assert_same_as_tract(&m, &[&[3, 4]]);
    }

    #[test]
    fn a_product_of_two_variables_matches_tract() {
        let mut m = TypedModel::default();
        let a = m.add_source("a", f32::fact([2, 3, 4])).unwrap();
        let b = m.add_source("b", f32::fact([2, 4, 5])).unwrap();
        let y = m.wire_node("bmm", einsum("bik,bkj->bij"), &[a, b]).unwrap()[0];
        m.select_output_outlets(&[y]).unwrap();
        assert_same_as_tract(&m, &[&[2, 3, 4], &[2, 4, 5]]);
    }

    #[test]
    fn broadcasting_binary_operators_match_tract() {
        let mut m = TypedModel::default();
        let a = m.add_source("a", f32::fact([2, 1, 3])).unwrap();
        let b = m.add_source("b", f32::fact([1, 4, 1])).unwrap();
        let sum = m.wire_node("add", math::add(), &[a, b]).unwrap()[0];
        let s = m.add_const("s", tensor(&[1, 1, 1], 5)).unwrap();
        let scaled = m.wire_node("mul", math::mul(), &[sum, s]).unwrap()[0];
        let diff = m.wire_node("sub", math::sub(), &[s, scaled]).unwrap()[0];
        let low = m.wire_node("min", math::min(), &[diff, sum]).unwrap()[0];
        let c = m.add_const("c", tensor(&[2, 4, 3], 6)).unwrap();
        let ratio = m.wire_node("div", math::div(), &[low, c]).unwrap()[0];
        m.select_output_outlets(&[ratio, sum]).unwrap();
        assert_same_as_tract(&m, &[&[2, 1, 3], &[1, 4, 1]]);
    }

    #[test]
    fn slices_concatenations_and_axis_changes_match_tract() {
        let mut m = TypedModel::default();
        let x = m.add_source("x", f32::fact([2, 5, 3])).unwrap();
        let tail = m.wire_node("slice", Slice::new(1, 2, 5), &[x]).unwrap()[0];
        let k = m.add_const("k", tensor(&[2, 1, 3], 7)).unwrap();
        let joined = m
            .wire_node("concat", TypedConcat::new(1), &[k, tail, x])
            .unwrap()[0];
        let moved = m.wire_node("move", AxisOp::Move(2, 0), &[joined]).unwrap()[0];
        let added = m.wire_node("add_axis", AxisOp::Add(1), &[moved]).unwrap()[0];
        let removed = m.wire_node("rm_axis", AxisOp::Rm(1), &[added]).unwrap()[0];
        m.select_output_outlets(&[removed, tail]).unwrap();
        assert_same_as_tract(&m, &[&[2, 5, 3]]);
    }

    #[test]
    fn an_unsupported_operator_is_refused_naming_its_node() {
        let mut m = TypedModel::default();
        let x = m.add_source("x", f32::fact([4])).unwrap();
        let y = m.wire_node("the_exp", math::exp(), &[x]).unwrap()[0];
        m.select_output_outlets(&[y]).unwrap();
        let refusal = StaticPlan::compile(&m).unwrap_err();
        assert_eq!(refusal.node, "the_exp");
        assert!(refusal.reason.contains("not supported"), "{refusal}");
    }

    #[test]
    fn a_symbolic_shape_is_refused() {
        let mut m = TypedModel::default();
        let n = m.symbols.sym("N");
        let x = m.add_source("x", f32::fact(&[n.to_dim()])).unwrap();
        m.select_output_outlets(&[x]).unwrap();
        let refusal = StaticPlan::compile(&m).unwrap_err();
        assert!(refusal.reason.contains("symbolic"), "{refusal}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The blocked kernel equals the textbook product for every shape,
        /// including blocks narrower than a vector and odd column counts.
        #[test]
        fn the_matrix_vector_kernel_is_the_product(rows in 1usize..150, cols in 1usize..40, seed in 0u64..1000) {
            let w = values(rows * cols, seed);
            let x = values(cols, seed + 1);
            let arch = pulp::Arch::new();
            let packed = PackedMatrix::pack(rows, cols, arch.dispatch(Lanes), |r, c| w[r * cols + c]);
            let mut y = vec![f32::NAN; rows];
            struct Run<'a>(&'a PackedMatrix, &'a [f32], &'a mut [f32]);
            impl pulp::WithSimd for Run<'_> {
                type Output = ();
                #[inline(always)]
                fn with_simd<S: pulp::Simd>(self, simd: S) {
                    matvec(simd, self.0, self.1, self.2);
                }
            }
            arch.dispatch(Run(&packed, &x, &mut y));
            for r in 0..rows {
                let want: f32 = (0..cols).map(|c| w[r * cols + c] * x[c]).sum();
                prop_assert!((y[r] - want).abs() <= 1e-5 * (cols as f32), "row {}: {} vs {}", r, y[r], want);
            }
        }
    }
}
