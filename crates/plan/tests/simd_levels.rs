//! Every SIMD level the kernels have, forced: the matrix-vector kernel
//! against the textbook product, on every machine that has the level;
//! the levels this machine lacks are reported, not silently skipped.

mod reference;

use std::sync::Arc;

use proptest::prelude::*;
use reference::{einsum, floats, tensor};
use tactile_plan::{SimdLevel, StaticPlan, UnsupportedReason};
use tract_core::prelude::*;

fn report_missing_levels() {
    let missing: Vec<String> = SimdLevel::ALL
        .iter()
        .filter(|l| !l.is_available())
        .map(|l| l.to_string())
        .collect();
    if !missing.is_empty() {
        eprintln!(
            "SIMD levels this machine cannot run (not tested here): {}",
            missing.join(", ")
        );
    }
}

/// `y = W x` for a constant `rows x cols` `W`, run at `level`, against the
/// textbook sum; `Err` names the first row off by more than
/// `2 · cols · ε · Σ |w x|`.
fn check_matvec(rows: usize, cols: usize, seed: u64, level: SimdLevel) -> Result<(), String> {
    let w = tensor(&[rows, cols], seed);
    let mut m = TypedModel::default();
    let x = m.add_source("x", f32::fact([cols])).unwrap();
    let wc = m.add_const("w", w.clone()).unwrap();
    let y = m.wire_node("mv", einsum("nk,k->n"), &[wc, x]).unwrap()[0];
    m.select_output_outlets(&[y]).unwrap();
    let plan = Arc::new(StaticPlan::compile_at(&m, level).map_err(|e| e.to_string())?);
    assert_eq!(plan.simd_level(), level);
    let xs = tensor(&[cols], seed + 1);
    let mut state = plan.spawn();
    state.input_mut(0).copy_from_slice(floats(&xs));
    state.run().map_err(|e| e.to_string())?;
    let (w, xs) = (floats(&w), floats(&xs));
    for (r, &got) in state.output(0).iter().enumerate() {
        let row = &w[r * cols..(r + 1) * cols];
        let want: f32 = row.iter().zip(xs).map(|(a, b)| a * b).sum();
        let scale: f32 = row.iter().zip(xs).map(|(a, b)| (a * b).abs()).sum();
        let tol = 2.0 * cols as f32 * f32::EPSILON * scale.max(f32::MIN_POSITIVE);
        if (got - want).abs() > tol {
            return Err(format!(
                "{level}: row {r}: {got} vs {want} (tolerance {tol})"
            ));
        }
    }
    Ok(())
}

#[test]
fn a_level_this_machine_lacks_is_refused() {
    report_missing_levels();
    let mut m = TypedModel::default();
    let x = m.add_source("x", f32::fact([2])).unwrap();
    m.select_output_outlets(&[x]).unwrap();
    for level in SimdLevel::ALL {
        match StaticPlan::compile_at(&m, level) {
            Ok(plan) => assert!(level.is_available() && plan.simd_level() == level),
            Err(e) => {
                assert!(!level.is_available());
                assert_eq!(e.node, None);
                assert_eq!(e.reason, UnsupportedReason::SimdLevel { level });
            }
        }
    }
    assert!(SimdLevel::detected().is_available());
    assert!(SimdLevel::Scalar.is_available());
}

#[test]
fn every_block_shape_is_the_product_at_every_level() {
    report_missing_levels();
    // Rows straddling 1, 2, 3 and 4 vectors per block at 1, 4, 8 and 16
    // lanes, and several blocks; even, odd and single columns.
    for level in SimdLevel::ALL.into_iter().filter(|l| l.is_available()) {
        for rows in [1, 3, 4, 5, 8, 9, 15, 16, 17, 31, 33, 47, 63, 64, 65, 129] {
            for cols in [1, 2, 3, 10] {
                check_matvec(rows, cols, (rows * 100 + cols) as u64, level).unwrap();
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn the_kernel_is_the_textbook_product_at_every_level(
        rows in 1usize..150,
        cols in 1usize..40,
        seed in any::<u64>(),
    ) {
        for level in SimdLevel::ALL.into_iter().filter(|l| l.is_available()) {
            check_matvec(rows, cols, seed, level).map_err(TestCaseError::fail)?;
        }
    }
}
