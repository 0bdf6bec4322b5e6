//! Hand-built graphs in the shapes the exporter's networks take after
//! decluttering, compared with tract's plan at every SIMD level; refusals.

mod reference;

use reference::{assert_same_as_tract, einsum, floats, inputs_for, tensor, tract_outputs};
use tactile_plan::{StaticPlan, StaticRuntime, UnsupportedReason};
use tract_core::ops::array::{Slice, TypedConcat};
use tract_core::ops::change_axes::AxisOp;
use tract_core::ops::lstm_cell::LstmEpilogue;
use tract_core::ops::math;
use tract_core::prelude::*;
use tract_core::runtime::Runtime;

/// x (1 x 10 x 9) -> W1 (33 x 10 x 9) + b -> relu -> W2 (70 x 33), as a
/// network's first and second layers are after decluttering.
fn dense_layer_stack() -> TypedModel {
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
    m
}

#[test]
fn a_dense_layer_stack_matches_tract() {
    assert_same_as_tract(&dense_layer_stack(), 90 + 33);
}

#[test]
fn a_constant_first_operand_and_a_permuted_vector_match_tract() {
    // W (5 x 4 x 3) contracted with x (3 x 4) read in another order: the
    // vector is gathered.
    let mut m = TypedModel::default();
    let x = m.add_source("x", f32::fact([3, 4])).unwrap();
    let w = m.add_const("w", tensor(&[5, 4, 3], 4)).unwrap();
    let y = m.wire_node("mv", einsum("nab,ba->n"), &[w, x]).unwrap()[0];
    m.select_output_outlets(&[y]).unwrap();
    assert_same_as_tract(&m, 12);
}

#[test]
fn a_product_of_two_variables_matches_tract() {
    let mut m = TypedModel::default();
    let a = m.add_source("a", f32::fact([2, 3, 4])).unwrap();
    let b = m.add_source("b", f32::fact([2, 4, 5])).unwrap();
    let y = m.wire_node("bmm", einsum("bik,bkj->bij"), &[a, b]).unwrap()[0];
    m.select_output_outlets(&[y]).unwrap();
    assert_same_as_tract(&m, 4);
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
    assert_same_as_tract(&m, 1);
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
    assert_same_as_tract(&m, 1);
}

#[test]
fn the_plan_runs_through_tracts_runtime_interface() {
    let model = dense_layer_stack();
    let inputs = inputs_for(&model, 100);
    let want = tract_outputs(&model, &inputs);
    let runnable = StaticRuntime::default().prepare(model).unwrap();
    let mut state = runnable.spawn().unwrap();
    for _ in 0..2 {
        let got = state
            .run(inputs.iter().cloned().map(TValue::from).collect())
            .unwrap();
        assert_eq!(got.len(), want.len());
        assert_eq!(got[0].shape(), want[0].shape());
        for (g, w) in floats(&got[0]).iter().zip(floats(&want[0])) {
            assert!(reference::close(*g, *w, 123), "{g} vs tract {w}");
        }
    }
    let wrong = tvec![tensor(&[1, 10, 8], 0).into_tvalue()];
    let refusal = state.run(wrong).unwrap_err();
    assert!(refusal.to_string().contains("input 0"), "{refusal:#}");
}

#[test]
fn an_unsupported_operator_is_refused_naming_its_node() {
    let mut m = TypedModel::default();
    let x = m.add_source("x", f32::fact([4])).unwrap();
    let y = m.wire_node("the_exp", math::exp(), &[x]).unwrap()[0];
    m.select_output_outlets(&[y]).unwrap();
    let refusal = StaticPlan::compile(&m).unwrap_err();
    assert_eq!(refusal.node.as_deref(), Some("the_exp"));
    assert!(
        matches!(refusal.reason, UnsupportedReason::Operator { .. }),
        "{refusal}"
    );
}

#[test]
fn a_binary_operator_outside_the_six_is_refused() {
    let mut m = TypedModel::default();
    let x = m.add_source("x", f32::fact([4])).unwrap();
    let two = m.add_const("two", tensor1(&[2.0f32])).unwrap();
    let y = m.wire_node("pow", math::pow(), &[x, two]).unwrap()[0];
    m.select_output_outlets(&[y]).unwrap();
    let refusal = StaticPlan::compile(&m).unwrap_err();
    assert_eq!(refusal.node.as_deref(), Some("pow"));
    assert!(
        matches!(refusal.reason, UnsupportedReason::BinaryOperator { .. }),
        "{refusal}"
    );
}

#[test]
fn a_symbolic_shape_is_refused() {
    let mut m = TypedModel::default();
    let n = m.symbols.sym("N");
    let x = m.add_source("x", f32::fact(&[n.to_dim()])).unwrap();
    m.select_output_outlets(&[x]).unwrap();
    let refusal = StaticPlan::compile(&m).unwrap_err();
    assert!(
        matches!(refusal.reason, UnsupportedReason::SymbolicShape { .. }),
        "{refusal}"
    );
}

#[test]
fn a_non_f32_tensor_is_refused() {
    let mut m = TypedModel::default();
    let x = m.add_source("x", i32::fact([3])).unwrap();
    m.select_output_outlets(&[x]).unwrap();
    let refusal = StaticPlan::compile(&m).unwrap_err();
    assert_eq!(
        refusal.reason,
        UnsupportedReason::ElementType {
            datum_type: i32::datum_type()
        }
    );
}

#[test]
fn an_lstm_cell_over_two_rows_is_refused() {
    let mut m = TypedModel::default();
    let preact = m.add_source("preact", f32::fact([2, 8])).unwrap();
    let c = m.add_source("c", f32::fact([2, 2])).unwrap();
    let hc = m
        .wire_node("cell", LstmEpilogue { hidden: 2 }, &[preact, c])
        .unwrap();
    m.select_output_outlets(&hc).unwrap();
    let refusal = StaticPlan::compile(&m).unwrap_err();
    assert_eq!(refusal.reason, UnsupportedReason::LstmBatch { rows: 2 });
}
