//! Independent reference implementations straight from the definitions, with
//! compensated sums so that their own rounding is negligible next to the
//! tolerances, plus the test games shared by the integration tests.
#![allow(dead_code)]

use proptest::prelude::*;

/// Neumaier summation.
#[derive(Default, Clone, Copy)]
pub struct Sum {
    sum: f64,
    carry: f64,
}

impl Sum {
    pub fn add(&mut self, x: f64) {
        let t = self.sum + x;
        self.carry += if self.sum.abs() >= x.abs() {
            (self.sum - t) + x
        } else {
            (x - t) + self.sum
        };
        self.sum = t;
    }
    pub fn value(self) -> f64 {
        self.sum + self.carry
    }
}

pub fn names(m: usize) -> Vec<String> {
    (0..m).map(|i| format!("player{i}")).collect()
}

fn factorial(n: usize) -> f64 {
    (1..=n).map(|k| k as f64).product()
}

/// Every permutation of `0..m`, by Heap's algorithm.
pub fn permutations(m: usize) -> Vec<Vec<usize>> {
    fn heap(k: usize, a: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if k <= 1 {
            out.push(a.clone());
            return;
        }
        heap(k - 1, a, out);
        for i in 0..k - 1 {
            if k.is_multiple_of(2) {
                a.swap(i, k - 1);
            } else {
                a.swap(0, k - 1);
            }
            heap(k - 1, a, out);
        }
    }
    let mut out = Vec::new();
    heap(m, &mut (0..m).collect(), &mut out);
    out
}

/// Shapley values as the average marginal contribution over all `m!` orders.
pub fn shapley_by_permutations(m: usize, v: &[f64]) -> Vec<f64> {
    let mut sums = vec![Sum::default(); m];
    let perms = permutations(m);
    for order in &perms {
        let mut prefix = 0usize;
        for &p in order {
            sums[p].add(v[prefix | 1 << p] - v[prefix]);
            prefix |= 1 << p;
        }
    }
    sums.iter()
        .map(|s| s.value() / perms.len() as f64)
        .collect()
}

/// Shapley values from the subset formula with floating-point factorials
/// (fine for the small `m` it is used with).
pub fn shapley_by_subsets(m: usize, v: &[f64]) -> Vec<f64> {
    (0..m)
        .map(|i| {
            let mut acc = Sum::default();
            for s in 0..1usize << m {
                if s >> i & 1 == 0 {
                    let k = s.count_ones() as usize;
                    let w = factorial(k) * factorial(m - k - 1) / factorial(m);
                    acc.add(w * (v[s | 1 << i] - v[s]));
                }
            }
            acc.value()
        })
        .collect()
}

pub fn banzhaf_by_definition(m: usize, v: &[f64]) -> Vec<f64> {
    (0..m)
        .map(|i| {
            let mut acc = Sum::default();
            for s in 0..1usize << m {
                if s >> i & 1 == 0 {
                    acc.add(v[s | 1 << i] - v[s]);
                }
            }
            acc.value() / (1u64 << (m - 1)) as f64
        })
        .collect()
}

pub fn interaction_by_definition(m: usize, v: &[f64], i: usize, j: usize) -> f64 {
    let mut acc = Sum::default();
    for t in 0..1usize << m {
        if t >> i & 1 == 0 && t >> j & 1 == 0 {
            let k = t.count_ones() as usize;
            let w = factorial(k) * factorial(m - k - 2) / factorial(m - 1);
            let (a, b) = (1 << i, 1 << j);
            acc.add(w * ((v[t | a | b] - v[t | a]) - (v[t | b] - v[t])));
        }
    }
    acc.value()
}

pub fn range(v: &[f64]) -> f64 {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    hi - lo
}

/// The tolerance for an exact value of an `m`-player game whose scores span
/// `range`: a generous multiple of the rounding of O(m)-deep weighted sums.
pub fn tolerance(m: usize, range: f64) -> f64 {
    let m = m as f64 + 1.0;
    16.0 * m * m * f64::EPSILON * range + f64::MIN_POSITIVE
}

pub fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

/// What rounding each score by up to `eps * magnitude` (as when a test
/// builds one game from another) can move any exact value by: every value
/// is a combination of scores with absolute weights summing to at most 4.
pub fn input_rounding(magnitude: f64) -> f64 {
    8.0 * f64::EPSILON * magnitude
}

/// A random game: `2^m` scores `offset + spread * u` with `u` in `[-1, 1]`.
#[derive(Debug, Clone)]
pub struct Game {
    pub m: usize,
    pub scores: Vec<f64>,
}

impl Game {
    pub fn names(&self) -> Vec<String> {
        names(self.m)
    }
}

pub fn game(players: std::ops::RangeInclusive<usize>) -> impl Strategy<Value = Game> {
    let offset = prop_oneof![Just(0.0), -1e3..1e3f64, Just(1e9)];
    let spread = prop_oneof![Just(1.0), 1e-3..1e3f64];
    (players, offset, spread).prop_flat_map(|(m, offset, spread)| {
        proptest::collection::vec(-1.0..=1.0f64, 1usize << m).prop_map(move |u| Game {
            m,
            scores: u.iter().map(|x| offset + spread * x).collect(),
        })
    })
}

/// The scores of a game with player `k` inserted as a null player: the
/// coalition `S` scores what `S` without `k` scores in `v`.
pub fn with_null_player(m: usize, v: &[f64], k: usize) -> Vec<f64> {
    (0..1usize << (m + 1))
        .map(|s| {
            let low = s & ((1 << k) - 1);
            let high = (s >> (k + 1)) << k;
            v[high | low]
        })
        .collect()
}

/// The bitmask `s` with bits `i` and `j` exchanged.
pub fn swap_bits(s: usize, i: usize, j: usize) -> usize {
    let (bi, bj) = (s >> i & 1, s >> j & 1);
    if bi == bj { s } else { s ^ (1 << i | 1 << j) }
}

/// The game relabelled by `perm`: player `i` of `v` becomes player `perm[i]`.
pub fn relabel(v: &[f64], perm: &[usize]) -> Vec<f64> {
    let mut out = vec![0.0; v.len()];
    for (s, &x) in v.iter().enumerate() {
        let mut t = 0;
        for (i, &p) in perm.iter().enumerate() {
            if s >> i & 1 == 1 {
                t |= 1 << p;
            }
        }
        out[t] = x;
    }
    out
}
