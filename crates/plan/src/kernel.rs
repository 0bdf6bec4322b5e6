//! The packed matrix-vector kernel `y = W x`.

/// SIMD vectors of accumulators per column set in the matrix-vector
/// kernel: a packed block of `W` has `ACCUMULATORS x lanes` rows.
pub(crate) const ACCUMULATORS: usize = 4;

/// Most rows a block can have (AVX-512: 16 lanes).
const MAX_BLOCK: usize = ACCUMULATORS * 16;

/// `W` of a matrix-vector product, `rows x cols`, packed in blocks of rows
/// stored column after column (`[col][row in block]`), so the kernel reads
/// `W` once, in order. Blocks have [`ACCUMULATORS`] vectors of rows, the
/// last one as few as cover the remaining rows (zero-padded to a vector).
pub(crate) struct PackedMatrix {
    cols: usize,
    blocks: Vec<PackedBlock>,
    values: Vec<f32>,
}

struct PackedBlock {
    /// First row of `W` in the block.
    row: usize,
    /// Rows of `W` it holds (the rest of its vectors is padding).
    rows: usize,
    /// SIMD vectors per column, 1 to [`ACCUMULATORS`].
    vectors: usize,
    /// Where its columns start in `values`.
    offset: usize,
}

impl PackedMatrix {
    /// Packs the `rows x cols` matrix whose element `(r, c)` is `at(r, c)`
    /// for vectors of `lanes` floats (`lanes <= 16`).
    pub(crate) fn pack(
        rows: usize,
        cols: usize,
        lanes: usize,
        at: impl Fn(usize, usize) -> f32,
    ) -> Self {
        debug_assert!(lanes * ACCUMULATORS <= MAX_BLOCK);
        let mut blocks = Vec::new();
        let mut values = Vec::new();
        let mut row = 0;
        while row < rows {
            let vectors = (rows - row).div_ceil(lanes).min(ACCUMULATORS);
            let height = vectors * lanes;
            let n = height.min(rows - row);
            let offset = values.len();
            for col in 0..cols {
                for lane in 0..height {
                    values.push(if lane < n { at(row + lane, col) } else { 0.0 });
                }
            }
            blocks.push(PackedBlock {
                row,
                rows: n,
                vectors,
                offset,
            });
            row += n;
        }
        PackedMatrix {
            cols,
            blocks,
            values,
        }
    }
}

/// Lanes of an `f32` SIMD vector on the instruction set `pulp` picked.
pub(crate) struct Lanes;

impl pulp::WithSimd for Lanes {
    type Output = usize;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> usize {
        S::F32_LANES
    }
}

/// `y = W x`, block by block; `W` must have been packed for `S`'s lanes.
#[inline(always)]
pub(crate) fn matvec<S: pulp::Simd>(simd: S, w: &PackedMatrix, x: &[f32], y: &mut [f32]) {
    for block in &w.blocks {
        let packed = &w.values[block.offset..block.offset + w.cols * block.vectors * S::F32_LANES];
        let out = &mut y[block.row..block.row + block.rows];
        match block.vectors {
            1 => matvec_block::<S, 1>(simd, packed, x, out),
            2 => matvec_block::<S, 2>(simd, packed, x, out),
            3 => matvec_block::<S, 3>(simd, packed, x, out),
            _ => matvec_block::<S, ACCUMULATORS>(simd, packed, x, out),
        }
    }
}

/// One block of `N` vectors of rows: two sets of `N` accumulators (even
/// and odd columns) stay in registers, so the multiply-adds form `2N`
/// independent chains and `W` streams through once.
#[inline(always)]
fn matvec_block<S: pulp::Simd, const N: usize>(
    simd: S,
    packed: &[f32],
    x: &[f32],
    out: &mut [f32],
) {
    let zero = simd.splat_f32s(0.0);
    let (columns, _) = S::as_simd_f32s(packed);
    let mut even = [zero; N];
    let mut odd = [zero; N];
    let mut pairs = columns.chunks_exact(2 * N);
    let mut xs = x.chunks_exact(2);
    for (w, xk) in pairs.by_ref().zip(xs.by_ref()) {
        let (x0, x1) = (simd.splat_f32s(xk[0]), simd.splat_f32s(xk[1]));
        for i in 0..N {
            even[i] = simd.mul_add_e_f32s(w[i], x0, even[i]);
            odd[i] = simd.mul_add_e_f32s(w[N + i], x1, odd[i]);
        }
    }
    if let (Some(&xk), w) = (xs.remainder().first(), pairs.remainder()) {
        let x0 = simd.splat_f32s(xk);
        for i in 0..N {
            even[i] = simd.mul_add_e_f32s(w[i], x0, even[i]);
        }
    }
    let mut sums = [0.0f32; MAX_BLOCK];
    let (vectors, _) = S::as_mut_simd_f32s(&mut sums[..N * S::F32_LANES]);
    for i in 0..N {
        vectors[i] = simd.add_f32s(even[i], odd[i]);
    }
    out.copy_from_slice(&sums[..out.len()]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SimdLevel;

    #[test]
    fn every_level_has_the_lanes_it_declares() {
        for level in SimdLevel::ALL {
            if let Some(arch) = level.arch() {
                assert_eq!(arch.dispatch(Lanes), level.lanes(), "{level}");
            }
        }
    }
}
