//! The reference every test compares with: tract's own optimised plan of
//! the same model, run through tract's `Runtime` interface.

#![allow(dead_code)]

use std::sync::Arc;

use proptest::test_runner::Config;
use tactile_plan::{SimdLevel, StaticPlan};
use tract_core::ops::einsum::EinSum;
use tract_core::prelude::*;
use tract_core::runtime::{DefaultRuntime, Runtime};

/// An `f32` einsum of `expr` (`"nk,k->n"`).
pub fn einsum(expr: &str) -> EinSum {
    EinSum::new(expr.parse().unwrap(), f32::datum_type())
}

/// A proptest configuration of `n` cases that writes no regression files:
/// shrunk failures are kept as named tests instead.
pub fn cases(n: u32) -> Config {
    Config {
        cases: n,
        failure_persistence: None,
        ..Config::default()
    }
}

/// Deterministic values in [-1, 1) (xorshift on the seed).
pub fn values(n: usize, seed: u64) -> Vec<f32> {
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

/// A tensor of `shape` holding `values(.., seed)` mapped through `f`.
pub fn tensor_with(shape: &[usize], seed: u64, f: impl Fn(f32) -> f32) -> Tensor {
    let n = shape.iter().product();
    let data: Vec<f32> = values(n, seed).into_iter().map(f).collect();
    Tensor::from_shape(shape, &data).unwrap()
}

/// A tensor of `shape` with values in [-1, 1).
pub fn tensor(shape: &[usize], seed: u64) -> Tensor {
    tensor_with(shape, seed, |v| v)
}

pub fn floats(t: &Tensor) -> &[f32] {
    t.as_plain_ram().unwrap().as_slice::<f32>().unwrap()
}

/// Inputs for `model`: the tensors of its sources' shapes from `values`.
pub fn inputs_for(model: &TypedModel, seed: u64) -> Vec<Tensor> {
    model
        .input_outlets()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(i, &o)| {
            let fact = model.outlet_fact(o).unwrap();
            tensor(fact.shape.as_concrete().unwrap(), seed + i as u64)
        })
        .collect()
}

/// tract's optimised plan of `model` on `inputs`.
pub fn tract_outputs(model: &TypedModel, inputs: &[Tensor]) -> Vec<Tensor> {
    let runnable = DefaultRuntime.prepare(model.clone()).unwrap();
    runnable
        .run(inputs.iter().cloned().map(TValue::from).collect())
        .unwrap()
        .into_iter()
        .map(|v| v.into_tensor())
        .collect()
}

/// Whether `got` equals tract's `want` within `8 · terms · ε` relative to
/// `max(1, |want|)`, where `terms` bounds the products summed into one
/// output (1 for element-wise graphs).
pub fn close(got: f32, want: f32, terms: usize) -> bool {
    let tol = 8.0 * terms.max(1) as f32 * f32::EPSILON * want.abs().max(1.0);
    (got - want).abs() <= tol
}

/// Compiles `model` at `level`, runs it twice on `inputs` (a run leaves
/// nothing behind that changes the next) and compares every output with
/// tract's; `Err` describes the first difference.
pub fn compare_at(
    model: &TypedModel,
    inputs: &[Tensor],
    want: &[Tensor],
    terms: usize,
    level: SimdLevel,
) -> Result<(), String> {
    let plan = Arc::new(StaticPlan::compile_at(model, level).map_err(|e| e.to_string())?);
    let mut state = plan.spawn();
    for (i, t) in inputs.iter().enumerate() {
        state.input_mut(i).copy_from_slice(floats(t));
    }
    for run in 0..2 {
        state.run().map_err(|e| e.to_string())?;
        if want.len() != plan.output_count() {
            return Err(format!(
                "{} outputs, tract has {}",
                plan.output_count(),
                want.len()
            ));
        }
        for (k, want) in want.iter().enumerate() {
            let (got, want) = (state.output(k), floats(want));
            if got.len() != want.len() {
                return Err(format!(
                    "output {k}: {} values, tract {}",
                    got.len(),
                    want.len()
                ));
            }
            for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
                if !close(g, w, terms) {
                    return Err(format!(
                        "{level}, run {run}: output {k}[{i}]: {g} vs tract {w}"
                    ));
                }
            }
        }
    }
    Ok(())
}

/// [`compare_at`] at every level this machine has.
pub fn compare(model: &TypedModel, inputs: &[Tensor], terms: usize) -> Result<(), String> {
    let want = tract_outputs(model, inputs);
    for level in SimdLevel::ALL.into_iter().filter(|l| l.is_available()) {
        compare_at(model, inputs, &want, terms, level)?;
    }
    Ok(())
}

/// Asserts [`compare`] on inputs from `values`.
pub fn assert_same_as_tract(model: &TypedModel, terms: usize) {
    let inputs = inputs_for(model, 100);
    if let Err(e) = compare(model, &inputs, terms) {
        panic!("{e}");
    }
}
