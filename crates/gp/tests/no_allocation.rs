//! Single-point prediction with a reusable workspace must not touch the heap.
//! This file is its own test binary so that the counting allocator sees no other tests.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use tactile_gp::{FitOptions, GpRegressor, Hyperparameters, Kernel, MatRef, OnlineGp};

struct Counting;

thread_local! {
    // Per thread, so the test harness's own threads do not count.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards to the system allocator; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

#[test]
fn predicting_one_point_allocates_nothing() {
    let (n, d, p) = (100, 60, 9);
    let x: Vec<f64> = (0..n * d)
        .map(|i| ((i * 7919) % 1000) as f64 / 500.0 - 1.0)
        .collect();
    let y: Vec<f64> = (0..n * p)
        .map(|i| ((i * 104_729) % 1000) as f64 / 1000.0)
        .collect();
    let x = MatRef::from_row_major_slice(&x, n, d);
    let y = MatRef::from_row_major_slice(&y, n, p);
    let hyper = Hyperparameters::isotropic(Kernel::SquaredExponential, 1.0, 3.0, 1e-3);
    let gp = GpRegressor::new(hyper.clone(), FitOptions::standardised())
        .fit(x, y)
        .unwrap();
    let mut online = OnlineGp::from_samples(hyper, x, y, n, FitOptions::standardised()).unwrap();
    assert_eq!(online.len(), n);
    let mut ws = gp.workspace();
    let mut ws_online = online.workspace();
    let query: Vec<f64> = (0..d).map(|j| j as f64 / d as f64 - 0.5).collect();
    let (mut mean, mut var) = (vec![0.0; p], vec![0.0; p]);
    // Warm up: first calls may initialise lazily held state inside dependencies.
    gp.predict_one_into(&query, &mut ws, &mut mean, &mut var)
        .unwrap();
    online
        .predict_one_into(&query, &mut ws_online, &mut mean, &mut var)
        .unwrap();
    online
        .predict_mean_one_into(&query, &mut ws_online, &mut mean)
        .unwrap();

    let count = allocations_during(|| {
        for _ in 0..100 {
            gp.predict_one_into(&query, &mut ws, &mut mean, &mut var)
                .unwrap();
            gp.predict_mean_one_into(&query, &mut ws, &mut mean)
                .unwrap();
            online
                .predict_one_into(&query, &mut ws_online, &mut mean, &mut var)
                .unwrap();
            online
                .predict_mean_one_into(&query, &mut ws_online, &mut mean)
                .unwrap();
        }
    });
    assert_eq!(count, 0, "single-point prediction allocated {count} times");
    assert!(var.iter().all(|v| v.is_finite() && *v >= 0.0));

    // The sliding-window updates reuse their buffers as well.
    let sample: Vec<f64> = (0..d).map(|j| (j as f64).cos()).collect();
    let target = vec![0.25; p];
    online.push(&sample, &target).unwrap();
    let count = allocations_during(|| {
        for _ in 0..50 {
            let id = online.push(&sample, &target).unwrap();
            online.replace_target(id, &target).unwrap();
            online.pop_oldest().unwrap();
        }
    });
    assert_eq!(count, 0, "window updates allocated {count} times");
}
