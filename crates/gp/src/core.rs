//! The posterior state shared by [`crate::FittedGp`] and [`crate::OnlineGp`]: scaled
//! training inputs, standardised targets, the Cholesky factor `L` of
//! `K + (σ_n² + jitter) I`, `Z = L⁻¹ Y` and (lazily) `α = L⁻ᵀ Z`.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{MatMut, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::error::GpError;
use crate::kernel::{CheckedHyperparameters, dot, squared_distance};
use crate::scaling::OutputScaling;

const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Jitter escalation for a kernel matrix that is not numerically positive definite.
///
/// The factorisation is first tried with no jitter (or, for an online window, with the
/// jitter already in use); on a non-positive pivot the diagonal gets
/// `first · m`, then `growth` times more per retry, while the jitter stays
/// `≤ max · m`, where `m = σ_f² + σ_n²` is the mean diagonal. The jitter used is reported
/// by [`crate::FittedGp::jitter`] and [`crate::OnlineGp::jitter`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct JitterPolicy {
    /// First relative jitter tried after a failure.
    pub first: f64,
    /// Multiplier between retries (> 1).
    pub growth: f64,
    /// Largest relative jitter tried.
    pub max: f64,
}

impl Default for JitterPolicy {
    fn default() -> Self {
        Self {
            first: 1e-10,
            growth: 10.0,
            max: 1e-4,
        }
    }
}

impl JitterPolicy {
    pub(crate) fn check(&self) -> Result<(), GpError> {
        let ok = self.first.is_finite()
            && self.first > 0.0
            && self.growth.is_finite()
            && self.growth > 1.0
            && self.max.is_finite()
            && self.max >= 0.0;
        if ok {
            Ok(())
        } else {
            Err(GpError::InvalidOption {
                name: "jitter",
                reason: "first must be > 0, growth > 1 and max >= 0, all finite",
            })
        }
    }
}

/// Row-major rows in a buffer with headroom, so that dropping the first row is O(1)
/// and appending is amortised O(width).
#[derive(Debug, Clone)]
pub(crate) struct Rows {
    data: Vec<f64>,
    width: usize,
    start: usize,
    len: usize,
}

impl Rows {
    pub(crate) fn with_capacity(width: usize, capacity: usize) -> Self {
        Self {
            data: vec![0.0; width * 2 * capacity.max(1)],
            width,
            start: 0,
            len: 0,
        }
    }

    pub(crate) fn from_vec(data: Vec<f64>, width: usize) -> Self {
        let len = data.len().checked_div(width).unwrap_or(0);
        Self {
            data,
            width,
            start: 0,
            len,
        }
    }

    #[inline]
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    #[inline]
    pub(crate) fn as_slice(&self) -> &[f64] {
        &self.data[self.start * self.width..(self.start + self.len) * self.width]
    }

    #[inline]
    pub(crate) fn row(&self, i: usize) -> &[f64] {
        let o = (self.start + i) * self.width;
        &self.data[o..o + self.width]
    }

    #[inline]
    pub(crate) fn row_mut(&mut self, i: usize) -> &mut [f64] {
        let o = (self.start + i) * self.width;
        &mut self.data[o..o + self.width]
    }

    /// Appends a row; the caller guarantees `len < capacity`, so after compaction there
    /// is always room (the buffer holds twice the capacity).
    pub(crate) fn push(&mut self, row: &[f64]) {
        let rows_in_buffer = self.data.len() / self.width.max(1);
        if self.start + self.len == rows_in_buffer {
            let (s, e) = (
                self.start * self.width,
                (self.start + self.len) * self.width,
            );
            self.data.copy_within(s..e, 0);
            self.start = 0;
        }
        let o = (self.start + self.len) * self.width;
        self.data[o..o + self.width].copy_from_slice(row);
        self.len += 1;
    }

    pub(crate) fn pop_front(&mut self) {
        debug_assert!(self.len > 0);
        self.start += 1;
        self.len -= 1;
        if self.len == 0 {
            self.start = 0;
        }
    }

    pub(crate) fn pop_back(&mut self) {
        debug_assert!(self.len > 0);
        self.len -= 1;
    }
}

/// Reusable buffers for allocation-free single-point prediction.
///
/// Create one per model (or one sized for the largest model) and pass it to
/// `predict_one_into` / `predict_mean_one_into`; it grows only when handed a larger model.
#[derive(Debug, Clone, Default)]
pub struct PredictWorkspace {
    scaled: Vec<f64>,
    k: Vec<f64>,
    v: Vec<f64>,
}

impl PredictWorkspace {
    /// Buffers for up to `samples` training points of dimension `input_dim`.
    pub fn with_capacity(samples: usize, input_dim: usize) -> Self {
        Self {
            scaled: vec![0.0; input_dim],
            k: vec![0.0; samples],
            v: vec![0.0; samples],
        }
    }

    fn ensure(&mut self, samples: usize, input_dim: usize) {
        if self.scaled.len() < input_dim {
            self.scaled.resize(input_dim, 0.0);
        }
        if self.k.len() < samples {
            self.k.resize(samples, 0.0);
            self.v.resize(samples, 0.0);
        }
    }
}

#[derive(Debug, Clone)]
pub(crate) struct Core {
    pub(crate) hyper: CheckedHyperparameters,
    pub(crate) scaling: OutputScaling,
    pub(crate) policy: JitterPolicy,
    pub(crate) d: usize,
    pub(crate) p: usize,
    /// Row/column capacity of `l`, `z` and `alpha` (their column stride).
    pub(crate) cap: usize,
    /// Scaled inputs `x / ℓ`, n × d.
    pub(crate) xs: Rows,
    /// Standardised targets, n × p.
    pub(crate) ys: Rows,
    /// Lower Cholesky factor, column-major with stride `cap`; only `j ≤ i < n` is read.
    pub(crate) l: Vec<f64>,
    /// `L⁻¹ Y`, column-major n × p with stride `cap`.
    pub(crate) z: Vec<f64>,
    /// `L⁻ᵀ Z = (K + σ²I)⁻¹ Y` when `alpha_fresh`.
    pub(crate) alpha: Vec<f64>,
    pub(crate) alpha_fresh: bool,
    pub(crate) jitter: f64,
    /// Scratch for updates (length `cap + 1`).
    scratch: Vec<f64>,
    scratch_p: Vec<f64>,
}

/// Checks that every entry of `m` is finite.
pub(crate) fn check_finite(what: &'static str, m: MatRef<'_, f64>) -> Result<(), GpError> {
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            let value = m[(i, j)];
            if !value.is_finite() {
                return Err(GpError::NonFinite {
                    what,
                    row: i,
                    column: j,
                    value,
                });
            }
        }
    }
    Ok(())
}

pub(crate) fn check_finite_slice(what: &'static str, row: usize, v: &[f64]) -> Result<(), GpError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(column) => Err(GpError::NonFinite {
            what,
            row,
            column,
            value: v[column],
        }),
        None => Ok(()),
    }
}

pub(crate) fn check_len(what: &'static str, expected: usize, actual: usize) -> Result<(), GpError> {
    if expected == actual {
        Ok(())
    } else {
        Err(GpError::DimensionMismatch {
            what,
            expected,
            actual,
        })
    }
}

impl Core {
    /// An empty posterior with room for `cap` samples.
    pub(crate) fn empty(
        hyper: CheckedHyperparameters,
        scaling: OutputScaling,
        policy: JitterPolicy,
        cap: usize,
        headroom: bool,
    ) -> Self {
        let d = hyper.input_dim();
        let p = scaling.outputs();
        let (xs, ys) = if headroom {
            (Rows::with_capacity(d, cap), Rows::with_capacity(p, cap))
        } else {
            (
                Rows::from_vec(Vec::with_capacity(cap * d), d),
                Rows::from_vec(Vec::with_capacity(cap * p), p),
            )
        };
        Self {
            hyper,
            scaling,
            policy,
            d,
            p,
            cap,
            xs,
            ys,
            l: vec![0.0; cap * cap],
            z: vec![0.0; cap * p],
            alpha: vec![0.0; cap * p],
            alpha_fresh: true,
            jitter: 0.0,
            scratch: vec![0.0; cap + 1],
            scratch_p: vec![0.0; p],
        }
    }

    /// A posterior over exactly the rows of `x` (n × d) and `y` (n × p, target units);
    /// inputs are already validated.
    pub(crate) fn fit(
        hyper: CheckedHyperparameters,
        scaling: OutputScaling,
        policy: JitterPolicy,
        x: MatRef<'_, f64>,
        y: MatRef<'_, f64>,
    ) -> Result<Self, GpError> {
        let n = x.nrows();
        let d = hyper.input_dim();
        let p = scaling.outputs();
        let mut xs = vec![0.0; n * d];
        let mut row = vec![0.0; d];
        for i in 0..n {
            for (j, r) in row.iter_mut().enumerate() {
                *r = x[(i, j)];
            }
            hyper.scale_into(&row, &mut xs[i * d..(i + 1) * d]);
        }
        let mut ys = vec![0.0; n * p];
        for i in 0..n {
            for j in 0..p {
                ys[i * p + j] = (y[(i, j)] - scaling.offset()[j]) / scaling.scale()[j];
            }
        }
        let mut core = Self::empty(hyper, scaling, policy, n, false);
        core.xs = Rows::from_vec(xs, d);
        core.ys = Rows::from_vec(ys, p);
        core.refactor(0.0)?;
        core.refresh_alpha();
        Ok(core)
    }

    #[inline]
    pub(crate) fn n(&self) -> usize {
        self.xs.len()
    }

    #[inline]
    pub(crate) fn signal_variance(&self) -> f64 {
        self.hyper.signal_variance()
    }

    /// The diagonal added to the noise-free kernel matrix.
    #[inline]
    pub(crate) fn diagonal_noise(&self) -> f64 {
        self.hyper.noise_variance() + self.jitter
    }

    pub(crate) fn l_ref(&self) -> MatRef<'_, f64> {
        let n = self.n();
        MatRef::from_column_major_slice_with_stride(&self.l, n, n, self.cap.max(1))
    }

    pub(crate) fn alpha_ref(&self) -> MatRef<'_, f64> {
        debug_assert!(self.alpha_fresh);
        MatRef::from_column_major_slice_with_stride(&self.alpha, self.n(), self.p, self.cap.max(1))
    }

    #[inline]
    fn kernel(&self, a: &[f64], b: &[f64]) -> f64 {
        self.signal_variance() * self.hyper.kernel().correlation(squared_distance(a, b))
    }

    /// Fills the lower triangle of `L` with `K + (σ_n² + jitter) I`.
    fn fill_kernel_matrix(&mut self, jitter: f64) {
        let n = self.n();
        let cap = self.cap;
        let diag = self.signal_variance() + self.hyper.noise_variance() + jitter;
        for j in 0..n {
            self.l[j * cap + j] = diag;
            for i in j + 1..n {
                let v = self.kernel(self.xs.row(i), self.xs.row(j));
                self.l[j * cap + i] = v;
            }
        }
    }

    /// Factorises the current window from scratch, escalating the jitter from `start`.
    pub(crate) fn refactor(&mut self, start: f64) -> Result<(), GpError> {
        self.policy.check()?;
        let n = self.n();
        if n == 0 {
            self.jitter = start;
            self.alpha_fresh = true;
            return Ok(());
        }
        let mean_diag = self.signal_variance() + self.hyper.noise_variance();
        let mut mem = MemBuffer::new(cholesky_in_place_scratch::<f64>(
            n,
            Par::Seq,
            Default::default(),
        ));
        let mut jitter = start;
        loop {
            self.fill_kernel_matrix(jitter);
            let cap = self.cap;
            let view = MatMut::from_column_major_slice_with_stride_mut(&mut self.l, n, n, cap);
            match cholesky_in_place(
                view,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            ) {
                Ok(_) => break,
                Err(faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index }) => {
                    let next = (jitter * self.policy.growth).max(self.policy.first * mean_diag);
                    if next > self.policy.max * mean_diag {
                        return Err(GpError::NotPositiveDefinite { index, jitter });
                    }
                    jitter = next;
                }
            }
        }
        self.jitter = jitter;
        self.recompute_z();
        Ok(())
    }

    /// `Z = L⁻¹ Y` from the stored standardised targets.
    fn recompute_z(&mut self) {
        let (n, p, cap) = (self.n(), self.p, self.cap);
        for i in 0..n {
            let row = self.ys.row(i);
            for (j, &v) in row.iter().enumerate() {
                self.z[j * cap + i] = v;
            }
        }
        if n > 0 && p > 0 {
            let l = MatRef::from_column_major_slice_with_stride(&self.l, n, n, cap);
            let z = MatMut::from_column_major_slice_with_stride_mut(&mut self.z, n, p, cap);
            solve_lower_triangular_in_place(l, z, Par::Seq);
        }
        self.alpha_fresh = false;
    }

    /// `α = L⁻ᵀ Z`: one triangular solve with `p` right-hand sides.
    pub(crate) fn refresh_alpha(&mut self) {
        if self.alpha_fresh {
            return;
        }
        let (n, p, cap) = (self.n(), self.p, self.cap);
        for j in 0..p {
            self.alpha[j * cap..j * cap + n].copy_from_slice(&self.z[j * cap..j * cap + n]);
        }
        if n > 0 && p > 0 {
            let l = MatRef::from_column_major_slice_with_stride(&self.l, n, n, cap);
            let a = MatMut::from_column_major_slice_with_stride_mut(&mut self.alpha, n, p, cap);
            solve_upper_triangular_in_place(l.transpose(), a, Par::Seq);
        }
        self.alpha_fresh = true;
    }

    /// Solves `L v = b` in place for the first `n` entries of `b`.
    #[inline]
    fn forward_solve(&self, b: &mut [f64]) {
        let n = self.n();
        if n == 0 {
            return;
        }
        let l = MatRef::from_column_major_slice_with_stride(&self.l, n, n, self.cap);
        let v = faer::ColMut::from_slice_mut(&mut b[..n]).as_mat_mut();
        solve_lower_triangular_in_place(l, v, Par::Seq);
    }

    /// Appends a sample (scaled input, standardised target) by extending the factor:
    /// `l = L⁻¹ k`, `λ = √(k(x,x) + σ² − lᵀl)`, `z_new = (y − lᵀZ)/λ`. O(n² + nd + np).
    ///
    /// Requires `n < cap`. On a non-positive new pivot the window is refactorised with
    /// escalated jitter; if that fails too the sample is removed again.
    pub(crate) fn push(&mut self, xs: &[f64], ys: &[f64]) -> Result<(), GpError> {
        debug_assert!(self.n() < self.cap);
        let n = self.n();
        let cap = self.cap;
        let mut w = std::mem::take(&mut self.scratch);
        for (i, wi) in w.iter_mut().enumerate().take(n) {
            *wi = self.kernel(self.xs.row(i), xs);
        }
        self.forward_solve(&mut w);
        let pivot = self.signal_variance() + self.diagonal_noise() - dot(&w[..n], &w[..n]);
        self.xs.push(xs);
        self.ys.push(ys);
        if pivot > 0.0 && pivot.is_finite() {
            let lam = pivot.sqrt();
            for (j, &wj) in w.iter().enumerate().take(n) {
                self.l[j * cap + n] = wj;
            }
            self.l[n * cap + n] = lam;
            for (c, &yc) in ys.iter().enumerate() {
                let zc = &self.z[c * cap..c * cap + n];
                self.z[c * cap + n] = (yc - dot(&w[..n], zc)) / lam;
            }
            self.scratch = w;
            self.alpha_fresh = false;
            return Ok(());
        }
        self.scratch = w;
        let start = self.jitter;
        match self.refactor(start) {
            Ok(()) => Ok(()),
            Err(e) => {
                self.xs.pop_back();
                self.ys.pop_back();
                self.refactor(start)?;
                Err(e)
            }
        }
    }

    /// Drops the oldest sample. With `L = [[λ, 0], [w, L₂₂]]`, the factor of the remaining
    /// block is that of `L₂₂L₂₂ᵀ + wwᵀ`: a rank-one *update* (always stable, no
    /// cancellation) done by Givens rotations, which are applied to the rows of `Z` as well,
    /// so `Z` stays `L⁻¹Y` without a triangular solve. The result is written shifted one
    /// row and column up-left, in place. O(n² + np).
    pub(crate) fn pop_front(&mut self) {
        let n = self.n();
        debug_assert!(n > 0);
        let (cap, p) = (self.cap, self.p);
        let m = n - 1;
        let mut w = std::mem::take(&mut self.scratch);
        let mut zw = std::mem::take(&mut self.scratch_p);
        w[..m].copy_from_slice(&self.l[1..n]);
        for (c, zc) in zw.iter_mut().enumerate() {
            *zc = self.z[c * cap];
        }
        for j in 0..m {
            let ljj = self.l[(j + 1) * cap + (j + 1)];
            let wj = w[j];
            let r = ljj.hypot(wj);
            let (c, s) = (ljj / r, wj / r);
            self.l[j * cap + j] = r;
            // New column j (rows j+1..m) from old column j+1 (rows j+2..n).
            let (left, right) = self.l.split_at_mut((j + 1) * cap);
            let new_col = &mut left[j * cap + j + 1..j * cap + m];
            let old_col = &right[j + 2..n];
            let ws = &mut w[j + 1..m];
            for ((dst, &old), wi) in new_col.iter_mut().zip(old_col).zip(ws.iter_mut()) {
                let wv = *wi;
                *dst = c * old + s * wv;
                *wi = c * wv - s * old;
            }
            for (col, zwc) in zw.iter_mut().enumerate().take(p) {
                let old = self.z[col * cap + j + 1];
                self.z[col * cap + j] = c * old + s * *zwc;
                *zwc = c * *zwc - s * old;
            }
        }
        self.scratch = w;
        self.scratch_p = zw;
        self.xs.pop_front();
        self.ys.pop_front();
        self.alpha_fresh = false;
    }

    /// Replaces the standardised target of row `i`: `Z += (L⁻¹ eᵢ) δᵀ` with
    /// `δ = y_new − y_old`; `L⁻¹eᵢ` is zero above row `i`, so this costs O((n−i)² + (n−i)p).
    pub(crate) fn replace_target(&mut self, i: usize, ys: &[f64]) {
        let (n, cap) = (self.n(), self.cap);
        let mut delta = std::mem::take(&mut self.scratch_p);
        for (c, (dc, &new)) in delta.iter_mut().zip(ys).enumerate() {
            *dc = new - self.ys.row(i)[c];
        }
        self.ys.row_mut(i).copy_from_slice(ys);
        let mut u = std::mem::take(&mut self.scratch);
        u[i..n].fill(0.0);
        u[i] = 1.0;
        for j in i..n {
            let col = &self.l[j * cap..j * cap + n];
            u[j] /= col[j];
            let uj = u[j];
            for (ur, &lr) in u[j + 1..n].iter_mut().zip(&col[j + 1..n]) {
                *ur -= lr * uj;
            }
        }
        for (c, &dc) in delta.iter().enumerate() {
            let zc = &mut self.z[c * cap + i..c * cap + n];
            for (zr, &ur) in zc.iter_mut().zip(&u[i..n]) {
                *zr += ur * dc;
            }
        }
        self.scratch = u;
        self.scratch_p = delta;
        self.alpha_fresh = false;
    }

    /// Single-point prediction in target units: `mean[c]` for every output and, when
    /// `var` is given, the latent variance `σ_f² − vᵀv` (`v = L⁻¹k*`) scaled per output.
    /// Uses `α` when fresh and no variance is asked for (O(nd + np)); otherwise `vᵀZ`
    /// (O(nd + n² + np)). Allocates only when `ws` is too small.
    pub(crate) fn predict_one(
        &self,
        x: &[f64],
        ws: &mut PredictWorkspace,
        mean: &mut [f64],
        var: Option<&mut [f64]>,
    ) -> Result<(), GpError> {
        check_len("test input length", self.d, x.len())?;
        check_len("mean output length", self.p, mean.len())?;
        if let Some(v) = &var {
            check_len("variance output length", self.p, v.len())?;
        }
        check_finite_slice("test input", 0, x)?;
        let n = self.n();
        ws.ensure(n, self.d);
        let PredictWorkspace { scaled, k, v } = ws;
        let scaled = &mut scaled[..self.d];
        self.hyper.scale_into(x, scaled);
        let sf2 = self.signal_variance();
        let kern = self.hyper.kernel();
        let xs = self.xs.as_slice();
        for (i, ki) in k[..n].iter_mut().enumerate() {
            *ki =
                sf2 * kern.correlation(squared_distance(&xs[i * self.d..(i + 1) * self.d], scaled));
        }
        let cap = self.cap;
        let (offset, scale) = (self.scaling.offset(), self.scaling.scale());
        match var {
            None if self.alpha_fresh => {
                for c in 0..self.p {
                    mean[c] =
                        offset[c] + scale[c] * dot(&k[..n], &self.alpha[c * cap..c * cap + n]);
                }
            }
            var => {
                v[..n].copy_from_slice(&k[..n]);
                self.forward_solve(v);
                let vv = &v[..n];
                for c in 0..self.p {
                    let m = if self.alpha_fresh {
                        dot(&k[..n], &self.alpha[c * cap..c * cap + n])
                    } else {
                        dot(vv, &self.z[c * cap..c * cap + n])
                    };
                    mean[c] = offset[c] + scale[c] * m;
                }
                if let Some(var) = var {
                    let latent = (sf2 - dot(vv, vv)).max(0.0);
                    for c in 0..self.p {
                        var[c] = latent * scale[c] * scale[c];
                    }
                }
            }
        }
        Ok(())
    }

    /// `ln p(Y | X, θ) = −½ Σ_c ‖z_c‖² − p Σ_i ln L_ii − ½ n p ln 2π` (standardised units).
    pub(crate) fn log_marginal_likelihood(&self) -> f64 {
        let (n, p, cap) = (self.n(), self.p, self.cap);
        let mut fit = 0.0;
        for c in 0..p {
            let zc = &self.z[c * cap..c * cap + n];
            fit += dot(zc, zc);
        }
        let logdet: f64 = (0..n).map(|i| self.l[i * cap + i].ln()).sum();
        -0.5 * fit - p as f64 * logdet - 0.5 * (n * p) as f64 * LN_2PI
    }
}
