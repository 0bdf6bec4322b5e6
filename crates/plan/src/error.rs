use tract_core::prelude::DatumType;

use crate::SimdLevel;

/// Why a graph cannot run on the static plan: the node compilation stopped
/// at and what is not supported there.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{reason}", node.as_deref().map(|n| format!("node {n:?}: ")).unwrap_or_default())]
#[non_exhaustive]
pub struct Unsupported {
    /// Name of the node compilation stopped at; `None` for the graph's
    /// interface or the machine.
    pub node: Option<String>,
    /// What is not supported there.
    pub reason: UnsupportedReason,
}

impl Unsupported {
    pub(crate) fn at(node: &str, reason: UnsupportedReason) -> Unsupported {
        Unsupported {
            node: Some(node.to_owned()),
            reason,
        }
    }

    pub(crate) fn graph(reason: UnsupportedReason) -> Unsupported {
        Unsupported { node: None, reason }
    }
}

/// What the static plan does not cover.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum UnsupportedReason {
    /// An operator the plan has no instruction for.
    #[error("operator {op} is not supported")]
    Operator {
        /// tract's name of the operator (for the message only).
        op: String,
    },
    /// A binary operator other than add, sub, mul, div, max and min.
    #[error("binary operator {op} is not supported")]
    BinaryOperator {
        /// tract's name of the operator (for the message only).
        op: &'static str,
    },
    /// A quantised binary operator or einsum.
    #[error("a quantised {op} is not supported")]
    Quantised {
        /// `binary operator` or `einsum`.
        op: &'static str,
    },
    /// A tensor or constant of another element type than `f32`.
    #[error("a {datum_type:?} tensor is not supported (f32 only)")]
    ElementType {
        /// Its element type.
        datum_type: DatumType,
    },
    /// A shape with a symbol in it.
    #[error("the symbolic shape {shape} is not supported")]
    SymbolicShape {
        /// The shape, as tract writes it.
        shape: String,
    },
    /// A constant whose data is not in plain host memory.
    #[error("a constant not in plain memory is not supported")]
    ConstantNotInMemory,
    /// A slice whose start is symbolic or negative.
    #[error("the slice start {start} is not supported")]
    SliceStart {
        /// The start, as tract writes it.
        start: String,
    },
    /// tract's LSTM cell epilogue over more than one row.
    #[error("an LSTM cell over {rows} rows is not supported (batch 1 only)")]
    LstmBatch {
        /// Rows of its state.
        rows: usize,
    },
    /// An einsum that is not a product of two tensors into one.
    #[error("einsum {expr} is not a product of two tensors")]
    EinsumArity {
        /// The expression.
        expr: String,
    },
    /// An einsum whose expression has another rank than its operands.
    #[error("einsum {expr} does not match the rank of its {operand}")]
    EinsumRank {
        /// The expression.
        expr: String,
        /// `input 0`, `input 1` or `output`.
        operand: &'static str,
    },
    /// An einsum axis with two sizes neither of which broadcasts.
    #[error("einsum {expr}: axis {axis} has sizes {first} and {second}")]
    EinsumAxisSizes {
        /// The expression.
        expr: String,
        /// The axis letter.
        axis: char,
        /// The size seen first.
        first: usize,
        /// The conflicting size.
        second: usize,
    },
    /// An einsum of two variables too large for a table of index pairs.
    #[error("einsum {expr} of two variables with {products} products is too large")]
    EinsumTooLarge {
        /// The expression.
        expr: String,
        /// `outputs x summed` products it would tabulate.
        products: usize,
    },
    /// The graph's values do not fit the arena's 32-bit positions.
    #[error("the graph's values exceed 4 G floats")]
    ArenaTooLarge,
    /// A node reads a value that was not compiled before it.
    #[error("input {input} was not compiled before its reader")]
    UncompiledInput {
        /// The input's outlet, as tract writes it.
        input: String,
    },
    /// The instruction set asked for is not available on this machine.
    #[error("the {level} instruction set is not available on this machine")]
    SimdLevel {
        /// The instruction set.
        level: SimdLevel,
    },
    /// tract failed while describing the graph (evaluation order, facts,
    /// interface) or providing an activation kernel.
    #[error("tract: {message}")]
    Tract {
        /// tract's error chain.
        message: String,
    },
}

/// Why [`StaticState::run`](crate::StaticState::run) failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// tract's activation kernel refused a slice in an LSTM cell.
    #[error("node {node:?}: LSTM cell activation failed: {message}")]
    Activation {
        /// The cell's node.
        node: String,
        /// tract's error chain.
        message: String,
    },
    /// A run through tract's interface got another number of inputs than
    /// the model has.
    #[error("the model has {expected} inputs, {found} were given")]
    InputCount {
        /// Inputs of the model.
        expected: usize,
        /// Inputs given.
        found: usize,
    },
    /// An input given through tract's interface that is not an `f32`
    /// tensor of the model's shape.
    #[error("input {input}: expected f32 {expected:?}, found {found}")]
    Input {
        /// Which input.
        input: usize,
        /// The model's shape for it.
        expected: Vec<usize>,
        /// Element type and shape given.
        found: String,
    },
}

/// tract's error chain, one line.
pub(crate) fn tract_message(error: &tract_core::prelude::TractError) -> String {
    format!("{error:#}")
}
