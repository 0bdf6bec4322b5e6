//! Member sums `P_i = sum over S containing i of x(S)` for all players at once.
//!
//! Every exact value in this crate is a linear combination of such sums over a
//! reweighted table, so this is the one hot loop. The table is streamed in
//! chunks of `2^CHUNK_BITS` masks (8 KiB, resident in L1). Within a chunk, the
//! masks with the highest in-chunk bit set are the contiguous upper half:
//! their sum is that bit's contribution, and adding the upper half onto the
//! lower half folds the bit away, leaving the same problem one bit smaller.
//! A chunk therefore costs about `2 * 2^CHUNK_BITS` additions for all of its
//! bits together, in contiguous, vectorisable loops, and the additions form a
//! balanced tree (pairwise summation). The bits above the chunk are constant
//! within a chunk: the chunk totals are collected and folded the same way.
//! All `M` member sums together cost O(2^M) additions, against
//! O(M * 2^M) for the textbook loop over (mask, player) pairs.

/// Masks per chunk, as a power of two.
pub(crate) const CHUNK_BITS: usize = 10;
const CHUNK_LEN: usize = 1 << CHUNK_BITS;

/// `POPCOUNT[lo]` is the number of set bits of an in-chunk offset. A table,
/// because the portable x86-64 baseline has no popcount instruction.
pub(crate) static POPCOUNT: [u8; CHUNK_LEN] = popcount_table();

const fn popcount_table() -> [u8; CHUNK_LEN] {
    let mut t = [0u8; CHUNK_LEN];
    let mut i = 0;
    while i < CHUNK_LEN {
        t[i] = (i as u32).count_ones() as u8;
        i += 1;
    }
    t
}

/// Neumaier's compensated sum, for accumulating per-chunk results across up
/// to `2^(M - CHUNK_BITS)` chunks without a growing rounding error.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Compensated {
    sum: f64,
    carry: f64,
}

impl Compensated {
    pub(crate) fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.carry += (self.sum - t) + x;
        } else {
            self.carry += (x - t) + self.sum;
        }
        self.sum = t;
    }

    pub(crate) fn value(self) -> f64 {
        self.sum + self.carry
    }
}

/// Sum with eight independent lanes: vectorisable, and each lane sees an
/// eighth of the terms.
pub(crate) fn lane_sum(x: &[f64]) -> f64 {
    let mut lanes = [0.0f64; 8];
    let mut chunks = x.chunks_exact(8);
    for c in &mut chunks {
        for (lane, &v) in lanes.iter_mut().zip(c) {
            *lane += v;
        }
    }
    let rest: f64 = chunks.remainder().iter().sum();
    let [a, b, c, d, e, f, g, h] = lanes;
    (((a + b) + (c + d)) + ((e + f) + (g + h))) + rest
}

/// Folds `x` (length `2^bits`) in place: `out[b]` receives the sum of the
/// entries whose index has bit `b` set, and the total is returned. `x` is
/// left holding partial sums.
pub(crate) fn fold_member_sums(x: &mut [f64], out: &mut [f64]) -> f64 {
    debug_assert!(x.len().is_power_of_two());
    debug_assert_eq!(1usize << out.len(), x.len());
    let mut len = x.len();
    for bit in (0..out.len()).rev() {
        let half = len / 2;
        let (lower, upper) = x[..len].split_at_mut(half);
        out[bit] = lane_sum(upper);
        for (l, &u) in lower.iter_mut().zip(upper.iter()) {
            *l += u;
        }
        len = half;
    }
    x[0]
}

/// Per-player member sums and the total of a table.
#[derive(Debug, Clone)]
pub(crate) struct MemberSums {
    /// `per_player[i] = sum over S containing i of x(S)`.
    pub(crate) per_player: Vec<f64>,
    /// `sum over all S of x(S)`.
    pub(crate) total: f64,
}

/// Member sums of the table `x(S)`, `S` over `m` bits, that `fill(base, buf)`
/// writes chunk by chunk: `buf[lo] = x(base + lo)` for every `lo < buf.len()`.
/// Chunks arrive in increasing `base` order.
pub(crate) fn member_sums(m: usize, mut fill: impl FnMut(usize, &mut [f64])) -> MemberSums {
    let inner_bits = m.min(CHUNK_BITS);
    let outer_bits = m - inner_bits;
    let len = 1usize << inner_bits;
    let mut buf = [0.0f64; CHUNK_LEN];
    let buf = &mut buf[..len];
    let mut inner_out = [0.0f64; CHUNK_BITS];
    let inner_out = &mut inner_out[..inner_bits];
    let mut inner = [Compensated::default(); CHUNK_BITS];
    let mut chunk_totals = vec![0.0f64; 1usize << outer_bits];

    for (chunk, total) in chunk_totals.iter_mut().enumerate() {
        fill(chunk << inner_bits, buf);
        *total = fold_member_sums(buf, inner_out);
        for (acc, &s) in inner.iter_mut().zip(inner_out.iter()) {
            acc.add(s);
        }
    }

    let mut per_player = vec![0.0f64; m];
    let (low, high) = per_player.split_at_mut(inner_bits);
    for (p, acc) in low.iter_mut().zip(inner.iter()) {
        *p = acc.value();
    }
    let total = fold_member_sums(&mut chunk_totals, high);
    MemberSums { per_player, total }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(m: usize, x: &[f64]) -> (Vec<f64>, f64) {
        let mut p = vec![0.0; m];
        for (mask, &v) in x.iter().enumerate() {
            for (i, pi) in p.iter_mut().enumerate() {
                if mask >> i & 1 == 1 {
                    *pi += v;
                }
            }
        }
        (p, x.iter().sum())
    }

    #[test]
    fn member_sums_match_the_definition_below_and_above_the_chunk_size() {
        for m in [0, 1, 2, 5, CHUNK_BITS, CHUNK_BITS + 1, CHUNK_BITS + 3] {
            // Small integers: every sum is exact in f64, so equality is exact.
            let x: Vec<f64> = (0..1usize << m)
                .map(|k| ((k * 7919 + 13) % 97) as f64 - 48.0)
                .collect();
            let got = member_sums(m, |base, buf| {
                buf.copy_from_slice(&x[base..base + buf.len()])
            });
            let (p, total) = naive(m, &x);
            assert_eq!(got.per_player, p, "m={m}");
            assert_eq!(got.total, total, "m={m}");
        }
    }

    #[test]
    fn lane_sum_adds_every_entry_including_the_remainder() {
        for n in 0usize..40 {
            let x: Vec<f64> = (0..n).map(|k| k as f64).collect();
            assert_eq!(lane_sum(&x), (n * n.saturating_sub(1) / 2) as f64);
        }
    }

    #[test]
    fn compensated_sum_recovers_what_naive_summation_loses() {
        let mut c = Compensated::default();
        for x in [1.0, 1e100, 1.0, -1e100] {
            c.add(x);
        }
        assert_eq!(c.value(), 2.0);
    }
}
