//! Random small graphs of the element-wise and data-movement operators
//! (binary operators under broadcasting, slices, concatenations, axis
//! moves, insertions, removals, reshapes), compared with tract's own plan
//! at every SIMD level this machine has (tract's `test-rt` style: an
//! arbitrary problem, a check against the reference).

mod reference;

use proptest::prelude::*;
use reference::{cases, compare, inputs_for, tensor, tensor_with};
use tract_core::ops::array::{Slice, TypedConcat};
use tract_core::ops::binary::TypedBinOp;
use tract_core::ops::change_axes::AxisOp;
use tract_core::ops::math;
use tract_core::prelude::*;

// ---- element-wise binary operators under broadcasting --------------------

#[derive(Debug, Clone)]
struct BinaryProblem {
    op: usize,
    a: Vec<usize>,
    b: Vec<usize>,
    /// Which operand is a constant (at most one).
    constant: Option<usize>,
    seed: u64,
}

const BINARY_OPS: [fn() -> TypedBinOp; 6] = [
    math::add,
    math::sub,
    math::mul,
    math::div,
    math::max,
    math::min,
];

fn binary_problem() -> impl Strategy<Value = BinaryProblem> {
    (0..6usize, prop::collection::vec(1usize..5, 1..=4))
        .prop_flat_map(|(op, out)| {
            let rank = out.len();
            (
                Just(op),
                Just(out),
                prop::collection::vec(any::<bool>(), rank),
                prop::collection::vec(any::<bool>(), rank),
                prop_oneof![Just(None), Just(Some(0)), Just(Some(1))],
                any::<u64>(),
            )
        })
        .prop_map(|(op, out, unit_a, unit_b, constant, seed)| {
            let shape = |unit: &[bool]| -> Vec<usize> {
                out.iter()
                    .zip(unit)
                    .map(|(&d, &u)| if u { 1 } else { d })
                    .collect()
            };
            BinaryProblem {
                op,
                a: shape(&unit_a),
                b: shape(&unit_b),
                constant,
                seed,
            }
        })
}

impl BinaryProblem {
    fn check(&self) -> Result<(), String> {
        let mut m = TypedModel::default();
        // Divisors in [0.5, 2.5): the quotient stays well conditioned.
        let divisor = |v: f32| v + 1.5;
        let mut wire = |k: usize, shape: &[usize]| {
            let name = format!("in{k}");
            if self.constant == Some(k) {
                let t = if k == 1 && self.op == 3 {
                    tensor_with(shape, self.seed + 7, divisor)
                } else {
                    tensor(shape, self.seed + 7)
                };
                m.add_const(name, t).unwrap()
            } else {
                m.add_source(name, f32::fact(shape)).unwrap()
            }
        };
        let a = wire(0, &self.a);
        let b = wire(1, &self.b);
        let y = m.wire_node("op", BINARY_OPS[self.op](), &[a, b]).unwrap()[0];
        m.select_output_outlets(&[y]).unwrap();
        let mut inputs = inputs_for(&m, self.seed);
        if self.op == 3 && self.constant != Some(1) {
            let last = inputs.len() - 1;
            inputs[last] = tensor_with(&self.b, self.seed + 1, divisor);
        }
        compare(&m, &inputs, 1)
    }
}

// ---- slices, concatenations, axis moves, insertions, removals, reshapes ---

#[derive(Debug, Clone)]
struct SliceProblem {
    shape: Vec<usize>,
    axis: usize,
    start: usize,
    end: usize,
}

fn slice_problem() -> impl Strategy<Value = SliceProblem> {
    prop::collection::vec(1usize..6, 1..=4)
        .prop_flat_map(|shape| {
            let rank = shape.len();
            (Just(shape), 0..rank)
        })
        .prop_flat_map(|(shape, axis)| {
            let dim = shape[axis];
            (Just(shape), Just(axis), 0..dim)
        })
        .prop_flat_map(|(shape, axis, start)| {
            let dim = shape[axis];
            (Just(shape), Just(axis), Just(start), start + 1..=dim)
        })
        .prop_map(|(shape, axis, start, end)| SliceProblem {
            shape,
            axis,
            start,
            end,
        })
}

impl SliceProblem {
    fn check(&self) -> Result<(), String> {
        let mut m = TypedModel::default();
        let x = m.add_source("x", f32::fact(&self.shape)).unwrap();
        let slice = Slice::new(self.axis, self.start, self.end);
        let y = m.wire_node("slice", slice, &[x]).unwrap()[0];
        m.select_output_outlets(&[y]).unwrap();
        compare(&m, &inputs_for(&m, 3), 1)
    }
}

#[derive(Debug, Clone)]
struct ConcatProblem {
    shape: Vec<usize>,
    axis: usize,
    /// Each part's size along `axis`, and whether it is a constant.
    parts: Vec<(usize, bool)>,
}

fn concat_problem() -> impl Strategy<Value = ConcatProblem> {
    (
        prop::collection::vec(1usize..4, 1..=3),
        prop::collection::vec((1usize..4, any::<bool>()), 1..=3),
    )
        .prop_flat_map(|(shape, parts)| {
            let rank = shape.len();
            (Just(shape), 0..rank, Just(parts))
        })
        .prop_map(|(shape, axis, mut parts)| {
            // At least one variable part.
            parts[0].1 = false;
            ConcatProblem { shape, axis, parts }
        })
}

impl ConcatProblem {
    fn check(&self) -> Result<(), String> {
        let mut m = TypedModel::default();
        let mut wires = Vec::new();
        for (k, &(len, constant)) in self.parts.iter().enumerate() {
            let mut shape = self.shape.clone();
            shape[self.axis] = len;
            let name = format!("part{k}");
            wires.push(if constant {
                m.add_const(name, tensor(&shape, 50 + k as u64)).unwrap()
            } else {
                m.add_source(name, f32::fact(&shape)).unwrap()
            });
        }
        let concat = TypedConcat::new(self.axis);
        let y = m.wire_node("concat", concat, &wires).unwrap()[0];
        m.select_output_outlets(&[y]).unwrap();
        compare(&m, &inputs_for(&m, 5), 1)
    }
}

#[derive(Debug, Clone)]
struct AxisProblem {
    shape: Vec<usize>,
    from: usize,
    to: usize,
    /// Where a unit axis is inserted after the move (and removed again).
    added: usize,
    /// Merge axes `merge` and `merge + 1` of the moved tensor, if rank allows.
    merge: usize,
}

fn axis_problem() -> impl Strategy<Value = AxisProblem> {
    prop::collection::vec(1usize..5, 1..=4)
        .prop_flat_map(|shape| {
            let rank = shape.len();
            (Just(shape), 0..rank, 0..rank, 0..=rank, 0..rank)
        })
        .prop_map(|(shape, from, to, added, merge)| AxisProblem {
            shape,
            from,
            to,
            added,
            merge,
        })
}

impl AxisProblem {
    fn check(&self) -> Result<(), String> {
        let mut m = TypedModel::default();
        let x = m.add_source("x", f32::fact(&self.shape)).unwrap();
        let moved = m
            .wire_node("move", AxisOp::Move(self.from, self.to), &[x])
            .unwrap()[0];
        let added = m
            .wire_node("add", AxisOp::Add(self.added), &[moved])
            .unwrap()[0];
        // Read the aliased tensor through a gather so the alias is observed.
        let rank = self.shape.len() + 1;
        let back = m
            .wire_node("move_back", AxisOp::Move(self.added, rank - 1), &[added])
            .unwrap()[0];
        let removed = m.wire_node("rm", AxisOp::Rm(rank - 1), &[back]).unwrap()[0];
        let mut outputs = vec![moved, removed];
        let dims = m.outlet_fact(moved).unwrap().shape.to_tvec();
        if self.merge + 1 < dims.len() {
            let from: TVec<TDim> = dims[self.merge..self.merge + 2].into();
            let to: TVec<TDim> = tvec![from[0].clone() * from[1].clone()];
            let merged = m
                .wire_node("reshape", AxisOp::Reshape(self.merge, from, to), &[moved])
                .unwrap()[0];
            let last = dims.len() - 2;
            outputs.push(
                m.wire_node("move_merged", AxisOp::Move(0, last), &[merged])
                    .unwrap()[0],
            );
        }
        m.select_output_outlets(&outputs).unwrap();
        compare(&m, &inputs_for(&m, 9), 1)
    }
}

proptest! {
    #![proptest_config(cases(24))]

    #[test]
    fn binary_operators_broadcast_as_tract_does(p in binary_problem()) {
        p.check().map_err(TestCaseError::fail)?;
    }

    #[test]
    fn slices_match_tract(p in slice_problem()) {
        p.check().map_err(TestCaseError::fail)?;
    }

    #[test]
    fn concatenations_match_tract(p in concat_problem()) {
        p.check().map_err(TestCaseError::fail)?;
    }

    #[test]
    fn axis_moves_insertions_removals_and_reshapes_match_tract(p in axis_problem()) {
        p.check().map_err(TestCaseError::fail)?;
    }
}
