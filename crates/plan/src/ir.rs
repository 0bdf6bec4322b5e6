//! The compiled program: instructions over arena ranges.

use std::fmt;
use std::ops::Range;

use tract_core::prelude::TypedFact;
use tract_core::tract_linalg::element_wise::ElementWise;

use crate::SimdLevel;
use crate::kernel::PackedMatrix;

/// The element-wise binary operators the plan runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BinaryOp {
    Add,
    Sub,
    Mul,
    Div,
    Max,
    Min,
}

/// Where a binary operator reads its two operands (arena positions).
pub(crate) enum BinaryLayout {
    /// Both as long as the output, contiguous.
    Dense(usize, usize),
    /// `a` contiguous, `b` one value.
    DenseScalar(usize, usize),
    /// `a` one value, `b` contiguous.
    ScalarDense(usize, usize),
    /// Broadcast: the positions of `a` and `b` for each output element.
    Indexed(Vec<u32>, Vec<u32>),
}

/// One step of the program. Every `out` range lies after every range the
/// instruction reads, so the arena splits there without copies.
pub(crate) enum Instr {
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
    /// cell `c_prev`; `work` (4 x hidden) holds the activated gates; `h`,
    /// `c` follow `work` in the arena.
    LstmCell {
        node: String,
        hidden: usize,
        preact: Range<usize>,
        c_prev: Range<usize>,
        work: Range<usize>,
        h: Range<usize>,
        c: Range<usize>,
    },
}

/// A compiled graph: its program, the arena's initial contents (zeros and
/// the constants the program reads from it) and where inputs and outputs
/// live. Immutable and shared: each stream runs it through its own
/// [`StaticState`](crate::StaticState) ([`StaticPlan::spawn`]).
pub struct StaticPlan {
    pub(crate) program: Vec<Instr>,
    pub(crate) init: Vec<f32>,
    pub(crate) inputs: Vec<Range<usize>>,
    pub(crate) outputs: Vec<Range<usize>>,
    pub(crate) input_facts: Vec<TypedFact>,
    pub(crate) output_facts: Vec<TypedFact>,
    pub(crate) sigmoid: Box<dyn ElementWise<f32>>,
    pub(crate) tanh: Box<dyn ElementWise<f32>>,
    pub(crate) level: SimdLevel,
    pub(crate) arch: pulp::Arch,
}

impl StaticPlan {
    /// The instruction set the kernels were compiled for.
    pub fn simd_level(&self) -> SimdLevel {
        self.level
    }

    /// Number of instructions a run executes.
    pub fn instructions(&self) -> usize {
        self.program.len()
    }

    /// Floats in a state's arena (values, constants and scratch).
    pub fn arena_len(&self) -> usize {
        self.init.len()
    }

    /// Number of model inputs.
    pub fn input_count(&self) -> usize {
        self.inputs.len()
    }

    /// Number of model outputs.
    pub fn output_count(&self) -> usize {
        self.outputs.len()
    }

    /// Shape of model input `i`.
    ///
    /// # Panics
    /// If `i >= self.input_count()`.
    pub fn input_shape(&self, i: usize) -> &[usize] {
        concrete(&self.input_facts[i])
    }

    /// Shape of model output `i`.
    ///
    /// # Panics
    /// If `i >= self.output_count()`.
    pub fn output_shape(&self, i: usize) -> &[usize] {
        concrete(&self.output_facts[i])
    }
}

/// The shape of a fact compilation checked to be concrete.
fn concrete(fact: &TypedFact) -> &[usize] {
    fact.shape.as_concrete().unwrap_or_default()
}

impl fmt::Debug for StaticPlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("StaticPlan")
            .field("instructions", &self.program.len())
            .field("arena", &self.init.len())
            .field("inputs", &self.inputs)
            .field("outputs", &self.outputs)
            .field("level", &self.level)
            .finish_non_exhaustive()
    }
}
