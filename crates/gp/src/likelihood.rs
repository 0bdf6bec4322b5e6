use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Mat, Par};
use serde::{Deserialize, Serialize};

use crate::fitted::FittedGp;
use crate::kernel::squared_distance;

/// The log marginal likelihood and its gradient with respect to
/// `θ = [ln σ_f², ln ℓ_1, …, ln ℓ_m, ln σ_n²]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogMarginalLikelihood {
    /// `ln p(Y | X, θ)`.
    pub value: f64,
    /// `∂ ln p / ∂θ`, in the order of [`crate::Hyperparameters::to_log_vector`].
    pub gradient: Vec<f64>,
}

impl FittedGp {
    /// The log marginal likelihood and its analytic gradient,
    /// `∂/∂θ_i = ½ tr((ααᵀ − p K⁻¹) ∂K/∂θ_i)` summed over the `p` outputs, with
    /// `∂K/∂ln σ_f² = K_f`, `∂K/∂ln σ_n² = σ_n² I` and
    /// `∂k/∂ln ℓ_j = σ_f² h(r²) Δ_j²/ℓ_j²` (see the crate docs). The jitter, if any, is
    /// held fixed. O(n³ + n²(d + p)).
    ///
    /// The trace needs every entry of `K⁻¹`, so it is formed here from the Cholesky
    /// factor by two triangular solves against the identity; the posterior itself never
    /// uses an explicit inverse.
    pub fn log_marginal_likelihood_with_gradient(&self) -> LogMarginalLikelihood {
        let core = &self.core;
        let (n, d, p) = (core.n(), core.d, core.p);
        let hyper = &core.hyper;
        let m = hyper.n_log_parameters() - 2;
        let mut kinv = Mat::<f64>::identity(n, n);
        let l = core.l_ref();
        solve_lower_triangular_in_place(l, kinv.as_mut(), Par::Seq);
        solve_upper_triangular_in_place(l.transpose(), kinv.as_mut(), Par::Seq);
        let alpha = core.alpha_ref();
        let aat = alpha * alpha.transpose();
        let sf2 = core.signal_variance();
        let kern = hyper.kernel();
        let pf = p as f64;
        let xs = core.xs.as_slice();
        let (mut g_signal, mut g_noise) = (0.0, 0.0);
        let mut g_len = vec![0.0; m];
        for b in 0..n {
            let xb = &xs[b * d..(b + 1) * d];
            let w = pf * kinv[(b, b)] - aat[(b, b)];
            g_signal += w * sf2;
            g_noise += w;
            for a in b + 1..n {
                let xa = &xs[a * d..(a + 1) * d];
                let w = pf * kinv[(a, b)] - aat[(a, b)];
                let r2 = squared_distance(xa, xb);
                g_signal += 2.0 * w * sf2 * kern.correlation(r2);
                let h = 2.0 * w * sf2 * kern.length_scale_factor(r2);
                if m == 1 {
                    g_len[0] += h * r2;
                } else {
                    for ((g, &ua), &ub) in g_len.iter_mut().zip(xa).zip(xb) {
                        let t = ua - ub;
                        *g += h * t * t;
                    }
                }
            }
        }
        let mut gradient = Vec::with_capacity(m + 2);
        gradient.push(-0.5 * g_signal);
        gradient.extend(g_len.iter().map(|g| -0.5 * g));
        gradient.push(-0.5 * hyper.noise_variance() * g_noise);
        LogMarginalLikelihood {
            value: core.log_marginal_likelihood(),
            gradient,
        }
    }
}
