//! Random einsums (matrix-vector products with a constant, products of
//! two variables), tract's fused LSTM cell, and network-shaped chains of
//! them, compared with tract's own plan at every SIMD level this machine
//! has (tract's `test-rt` style: an arbitrary problem, a check against the
//! reference).

mod reference;

use proptest::prelude::*;
use reference::{cases, compare, einsum, inputs_for, tensor, tensor_with};
use tract_core::ops::array::{Slice, TypedConcat};
use tract_core::ops::lstm_cell::LstmEpilogue;
use tract_core::ops::math;
use tract_core::prelude::*;

// ---- einsums ---------------------------------------------------------------

/// `W x` for a constant `W` over output axes `a, b` and summed axes `k, l`,
/// every operand's axes in a random order, `x` possibly with an extra unit
/// axis `m`, `W` first or second.
#[derive(Debug, Clone)]
struct MatVecProblem {
    out: Vec<(char, usize)>,
    summed: Vec<(char, usize)>,
    w_order: Vec<usize>,
    x_order: Vec<usize>,
    out_order: Vec<usize>,
    unit_axis: bool,
    w_first: bool,
    seed: u64,
}

fn permutation(n: usize) -> impl Strategy<Value = Vec<usize>> {
    Just((0..n).collect::<Vec<_>>()).prop_shuffle()
}

fn matvec_problem() -> impl Strategy<Value = MatVecProblem> {
    (
        prop::collection::vec(1usize..13, 1..=2),
        prop::collection::vec(1usize..10, 1..=2),
    )
        .prop_flat_map(|(out, summed)| {
            let (no, ns) = (out.len(), summed.len());
            (
                Just(out),
                Just(summed),
                permutation(no + ns),
                permutation(ns + 1),
                permutation(no),
                any::<bool>(),
                any::<bool>(),
                any::<u64>(),
            )
        })
        .prop_map(
            |(out, summed, w_order, x_order, out_order, unit_axis, w_first, seed)| MatVecProblem {
                out: out
                    .into_iter()
                    .zip(['a', 'b'])
                    .map(|(d, c)| (c, d))
                    .collect(),
                summed: summed
                    .into_iter()
                    .zip(['k', 'l'])
                    .map(|(d, c)| (c, d))
                    .collect(),
                w_order,
                x_order,
                out_order,
                unit_axis,
                w_first,
                seed,
            },
        )
}

impl MatVecProblem {
    fn check(&self) -> Result<(), String> {
        let w_axes: Vec<(char, usize)> = self.out.iter().chain(&self.summed).copied().collect();
        let w_axes: Vec<(char, usize)> = self.w_order.iter().map(|&i| w_axes[i]).collect();
        let mut x_axes = self.summed.clone();
        x_axes.push(('m', 1));
        let mut x_axes: Vec<(char, usize)> = self.x_order.iter().map(|&i| x_axes[i]).collect();
        if !self.unit_axis {
            x_axes.retain(|&(c, _)| c != 'm');
        }
        let out_axes: Vec<char> = self.out_order.iter().map(|&i| self.out[i].0).collect();
        let letters = |axes: &[(char, usize)]| axes.iter().map(|a| a.0).collect::<String>();
        let dims = |axes: &[(char, usize)]| axes.iter().map(|a| a.1).collect::<Vec<_>>();
        let (w_l, x_l) = (letters(&w_axes), letters(&x_axes));
        let out_l: String = out_axes.iter().collect();
        let expr = if self.w_first {
            format!("{w_l},{x_l}->{out_l}")
        } else {
            format!("{x_l},{w_l}->{out_l}")
        };
        let mut m = TypedModel::default();
        let x = m.add_source("x", f32::fact(dims(&x_axes))).unwrap();
        let terms: usize = self.summed.iter().map(|a| a.1).product();
        let scale = 1.0 / (terms as f32).sqrt();
        let w = m
            .add_const("w", tensor_with(&dims(&w_axes), self.seed, |v| v * scale))
            .unwrap();
        let operands = if self.w_first { [w, x] } else { [x, w] };
        let y = m.wire_node("mv", einsum(&expr), &operands).unwrap()[0];
        m.select_output_outlets(&[y]).unwrap();
        compare(&m, &inputs_for(&m, self.seed + 1), terms).map_err(|e| format!("{expr}: {e}"))
    }
}

/// A batched product of two variables `a[b?, i, k] b[b?, k, j] -> y[b?, i, j]`
/// with every operand's axes in a random order.
#[derive(Debug, Clone)]
struct PairsProblem {
    sizes: Vec<usize>,
    batch: bool,
    orders: [Vec<usize>; 3],
    seed: u64,
}

fn pairs_problem() -> impl Strategy<Value = PairsProblem> {
    (
        prop::collection::vec(1usize..5, 4),
        any::<bool>(),
        permutation(3),
        permutation(3),
        permutation(3),
        any::<u64>(),
    )
        .prop_map(|(sizes, batch, a, b, y, seed)| PairsProblem {
            sizes,
            batch,
            orders: [a, b, y],
            seed,
        })
}

impl PairsProblem {
    fn check(&self) -> Result<(), String> {
        let size = |c: char| self.sizes["zikj".find(c).unwrap()];
        let operand = |axes: [char; 3], order: &[usize]| -> String {
            order
                .iter()
                .map(|&i| axes[i])
                .filter(|&c| self.batch || c != 'z')
                .collect()
        };
        let a = operand(['z', 'i', 'k'], &self.orders[0]);
        let b = operand(['z', 'k', 'j'], &self.orders[1]);
        let y = operand(['z', 'i', 'j'], &self.orders[2]);
        let expr = format!("{a},{b}->{y}");
        let shape = |s: &str| s.chars().map(size).collect::<Vec<_>>();
        let mut m = TypedModel::default();
        let wa = m.add_source("a", f32::fact(shape(&a))).unwrap();
        let wb = m.add_source("b", f32::fact(shape(&b))).unwrap();
        let out = m.wire_node("bmm", einsum(&expr), &[wa, wb]).unwrap()[0];
        m.select_output_outlets(&[out]).unwrap();
        compare(&m, &inputs_for(&m, self.seed), size('k')).map_err(|e| format!("{expr}: {e}"))
    }
}

// ---- tract's fused LSTM cell -----------------------------------------------

fn check_lstm_cell(hidden: usize, seed: u64) -> Result<(), String> {
    let mut m = TypedModel::default();
    let preact = m.add_source("preact", f32::fact([1, 4 * hidden])).unwrap();
    let c = m.add_source("c", f32::fact([1, hidden])).unwrap();
    let hc = m
        .wire_node("cell", LstmEpilogue { hidden }, &[preact, c])
        .unwrap();
    m.select_output_outlets(&hc).unwrap();
    // Pre-activations over [-4, 4): the activations saturate at both ends.
    let inputs = vec![
        tensor_with(&[1, 4 * hidden], seed, |v| 4.0 * v),
        tensor(&[1, hidden], seed + 1),
    ];
    compare(&m, &inputs, 4)
}

// ---- a network-shaped chain --------------------------------------------------

/// Dense layers `h <- act(W h + b)` on a `[1, n]` row, each activation one
/// of none, relu (`max(h, 0)`) or clip (`min(max(h, -1), 1)`), then the
/// last layer's output split in two halves and joined the other way round.
#[derive(Debug, Clone)]
struct ChainProblem {
    input: usize,
    layers: Vec<(usize, usize)>,
    seed: u64,
}

fn chain_problem() -> impl Strategy<Value = ChainProblem> {
    (
        1usize..24,
        prop::collection::vec((2usize..40, 0usize..3), 1..=3),
        any::<u64>(),
    )
        .prop_map(|(input, layers, seed)| ChainProblem {
            input,
            layers,
            seed,
        })
}

impl ChainProblem {
    fn check(&self) -> Result<(), String> {
        let mut m = TypedModel::default();
        let mut h = m.add_source("x", f32::fact([1, self.input])).unwrap();
        let mut width = self.input;
        let mut terms = 0;
        let scalar =
            |m: &mut TypedModel, name: String, v: f32| m.add_const(name, tensor2(&[[v]])).unwrap();
        for (l, &(n, act)) in self.layers.iter().enumerate() {
            let seed = self.seed.wrapping_add(10 * l as u64);
            let scale = 1.0 / (width as f32).sqrt();
            let w = m
                .add_const(
                    format!("w{l}"),
                    tensor_with(&[n, width], seed, |v| v * scale),
                )
                .unwrap();
            h = m
                .wire_node(format!("mm{l}"), einsum("mk,nk->mn"), &[h, w])
                .unwrap()[0];
            let b = m
                .add_const(format!("b{l}"), tensor(&[1, n], seed + 1))
                .unwrap();
            h = m
                .wire_node(format!("bias{l}"), math::add(), &[h, b])
                .unwrap()[0];
            if act >= 1 {
                let low = scalar(&mut m, format!("low{l}"), if act == 1 { 0.0 } else { -1.0 });
                h = m
                    .wire_node(format!("max{l}"), math::max(), &[h, low])
                    .unwrap()[0];
            }
            if act == 2 {
                let high = scalar(&mut m, format!("high{l}"), 1.0);
                h = m
                    .wire_node(format!("min{l}"), math::min(), &[h, high])
                    .unwrap()[0];
            }
            terms += width;
            width = n;
        }
        let half = width / 2;
        let head = m.wire_node("head", Slice::new(1, 0, half), &[h]).unwrap()[0];
        let tail = m
            .wire_node("tail", Slice::new(1, half, width), &[h])
            .unwrap()[0];
        let joined = m
            .wire_node("join", TypedConcat::new(1), &[tail, head])
            .unwrap()[0];
        m.select_output_outlets(&[joined, h]).unwrap();
        compare(&m, &inputs_for(&m, self.seed), terms)
    }
}

proptest! {
    #![proptest_config(cases(24))]

    #[test]
    fn matrix_vector_einsums_match_tract(p in matvec_problem()) {
        p.check().map_err(TestCaseError::fail)?;
    }

    #[test]
    fn einsums_of_two_variables_match_tract(p in pairs_problem()) {
        p.check().map_err(TestCaseError::fail)?;
    }

    #[test]
    fn lstm_cells_match_tract(hidden in 1usize..20, seed in any::<u64>()) {
        check_lstm_cell(hidden, seed).map_err(TestCaseError::fail)?;
    }

    #[test]
    fn network_shaped_chains_match_tract(p in chain_problem()) {
        p.check().map_err(TestCaseError::fail)?;
    }
}
