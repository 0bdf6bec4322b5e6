use serde::{Deserialize, Serialize};

use crate::error::GpError;

/// The stationary covariance family; every family uses ARD (or one shared) length scales.
///
/// With `r² = Σ_j (x_j − x'_j)² / ℓ_j²` and `σ_f²` the signal variance:
///
/// | kernel | `k(x, x')` |
/// |---|---|
/// | `SquaredExponential` | `σ_f² exp(−r²/2)` |
/// | `Matern32` | `σ_f² (1 + √3 r) exp(−√3 r)` |
/// | `Matern52` | `σ_f² (1 + √5 r + 5r²/3) exp(−√5 r)` |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Kernel {
    /// Squared exponential (RBF), infinitely differentiable sample paths.
    SquaredExponential,
    /// Matérn ν = 3/2, once-differentiable sample paths.
    Matern32,
    /// Matérn ν = 5/2, twice-differentiable sample paths.
    Matern52,
}

impl Kernel {
    /// The name configuration files spell it with (`squared-exponential`,
    /// `matern32`, `matern52`: serde's kebab-case of the variant).
    pub fn name(self) -> &'static str {
        match self {
            Kernel::SquaredExponential => "squared-exponential",
            Kernel::Matern32 => "matern32",
            Kernel::Matern52 => "matern52",
        }
    }
}

impl Kernel {
    /// Correlation `k / σ_f²` as a function of the scaled squared distance `r²`.
    #[inline(always)]
    pub(crate) fn correlation(self, r2: f64) -> f64 {
        match self {
            Kernel::SquaredExponential => (-0.5 * r2).exp(),
            Kernel::Matern32 => {
                let s = (3.0 * r2).sqrt();
                (1.0 + s) * (-s).exp()
            }
            Kernel::Matern52 => {
                let s = (5.0 * r2).sqrt();
                (1.0 + s + s * s / 3.0) * (-s).exp()
            }
        }
    }

    /// `h(r²)` with `∂k/∂ln ℓ_j = σ_f² h(r²) Δ_j²/ℓ_j²`; finite at `r = 0` for all three
    /// families, which is why the gradient is written in this form rather than via `∂k/∂r`.
    #[inline(always)]
    pub(crate) fn length_scale_factor(self, r2: f64) -> f64 {
        match self {
            Kernel::SquaredExponential => (-0.5 * r2).exp(),
            Kernel::Matern32 => 3.0 * (-(3.0 * r2).sqrt()).exp(),
            Kernel::Matern52 => {
                let s = (5.0 * r2).sqrt();
                (5.0 / 3.0) * (1.0 + s) * (-s).exp()
            }
        }
    }
}

/// Raw, unchecked hyperparameters, as stored on disk (serde, kebab-case).
///
/// `length_scales` holds either one value (isotropic: shared by every input dimension)
/// or one per input dimension (ARD). `noise_variance` is the Gaussian observation
/// noise `σ_n²` added to the diagonal of the training covariance. Values are in the
/// units of the (possibly standardised) targets. Validate with [`Hyperparameters::check`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Hyperparameters {
    /// Covariance family.
    pub kernel: Kernel,
    /// `σ_f² > 0`.
    pub signal_variance: f64,
    /// `σ_n² ≥ 0`.
    pub noise_variance: f64,
    /// `ℓ > 0`: one (isotropic) or one per input dimension (ARD).
    pub length_scales: Vec<f64>,
}

impl Hyperparameters {
    /// Isotropic hyperparameters: one length scale shared by every input dimension.
    pub fn isotropic(
        kernel: Kernel,
        signal_variance: f64,
        length_scale: f64,
        noise_variance: f64,
    ) -> Self {
        Self {
            kernel,
            signal_variance,
            noise_variance,
            length_scales: vec![length_scale],
        }
    }

    /// ARD hyperparameters: one length scale per input dimension.
    pub fn ard(
        kernel: Kernel,
        signal_variance: f64,
        length_scales: Vec<f64>,
        noise_variance: f64,
    ) -> Self {
        Self {
            kernel,
            signal_variance,
            noise_variance,
            length_scales,
        }
    }

    /// Validates the values for inputs of dimension `input_dim`.
    ///
    /// # Errors
    /// [`GpError::InvalidHyperparameter`] for a non-finite or non-positive variance or
    /// length scale, or a length-scale count that is neither 1 nor `input_dim`;
    /// [`GpError::InvalidOption`] for `input_dim == 0`.
    pub fn check(&self, input_dim: usize) -> Result<CheckedHyperparameters, GpError> {
        if input_dim == 0 {
            return Err(GpError::InvalidOption {
                name: "input dimension",
                reason: "must be at least 1",
            });
        }
        if !(self.signal_variance.is_finite() && self.signal_variance > 0.0) {
            return Err(GpError::InvalidHyperparameter {
                name: "signal-variance",
                index: 0,
                value: self.signal_variance,
                reason: "must be finite and > 0",
            });
        }
        if !(self.noise_variance.is_finite() && self.noise_variance >= 0.0) {
            return Err(GpError::InvalidHyperparameter {
                name: "noise-variance",
                index: 0,
                value: self.noise_variance,
                reason: "must be finite and >= 0",
            });
        }
        let m = self.length_scales.len();
        if m != 1 && m != input_dim {
            return Err(GpError::InvalidHyperparameter {
                name: "length-scales",
                index: m,
                value: m as f64,
                reason: "count must be 1 (isotropic) or the input dimension (ARD)",
            });
        }
        for (index, &value) in self.length_scales.iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                return Err(GpError::InvalidHyperparameter {
                    name: "length-scales",
                    index,
                    value,
                    reason: "must be finite and > 0",
                });
            }
        }
        let inverse_length_scales = (0..input_dim)
            .map(|j| 1.0 / self.length_scales[if m == 1 { 0 } else { j }])
            .collect();
        Ok(CheckedHyperparameters {
            raw: self.clone(),
            input_dim,
            inverse_length_scales,
        })
    }

    /// The log-hyperparameter vector `θ = [ln σ_f², ln ℓ_1, …, ln ℓ_m, ln σ_n²]`
    /// (the order of scikit-learn's `kernel.theta` for
    /// `ConstantKernel * RBF(ℓ) + WhiteKernel`).
    pub fn to_log_vector(&self) -> Vec<f64> {
        let mut theta = Vec::with_capacity(self.length_scales.len() + 2);
        theta.push(self.signal_variance.ln());
        theta.extend(self.length_scales.iter().map(|l| l.ln()));
        theta.push(self.noise_variance.ln());
        theta
    }

    /// Inverse of [`Hyperparameters::to_log_vector`]; `theta.len() - 2` length scales.
    ///
    /// # Errors
    /// [`GpError::DimensionMismatch`] when `theta` has fewer than 3 entries.
    pub fn from_log_vector(kernel: Kernel, theta: &[f64]) -> Result<Self, GpError> {
        if theta.len() < 3 {
            return Err(GpError::DimensionMismatch {
                what: "log-hyperparameter vector length",
                expected: 3,
                actual: theta.len(),
            });
        }
        let last = theta.len() - 1;
        Ok(Self {
            kernel,
            signal_variance: theta[0].exp(),
            noise_variance: theta[last].exp(),
            length_scales: theta[1..last].iter().map(|t| t.exp()).collect(),
        })
    }
}

/// Hyperparameters that passed [`Hyperparameters::check`] for a given input dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedHyperparameters {
    raw: Hyperparameters,
    input_dim: usize,
    inverse_length_scales: Vec<f64>,
}

impl CheckedHyperparameters {
    /// The validated raw values (serialisable).
    pub fn raw(&self) -> &Hyperparameters {
        &self.raw
    }

    /// Covariance family.
    pub fn kernel(&self) -> Kernel {
        self.raw.kernel
    }

    /// `σ_f²`.
    pub fn signal_variance(&self) -> f64 {
        self.raw.signal_variance
    }

    /// `σ_n²`.
    pub fn noise_variance(&self) -> f64 {
        self.raw.noise_variance
    }

    /// The input dimension the values were checked against.
    pub fn input_dim(&self) -> usize {
        self.input_dim
    }

    /// Whether one length scale is shared by all input dimensions.
    pub fn is_isotropic(&self) -> bool {
        self.raw.length_scales.len() == 1
    }

    /// Number of log hyperparameters (`2 + length-scale count`).
    pub fn n_log_parameters(&self) -> usize {
        self.raw.length_scales.len() + 2
    }

    /// Writes `x / ℓ` (elementwise) into `out`; both have length `input_dim`.
    #[inline]
    pub(crate) fn scale_into(&self, x: &[f64], out: &mut [f64]) {
        for ((o, &xi), &il) in out.iter_mut().zip(x).zip(&self.inverse_length_scales) {
            *o = xi * il;
        }
    }
}

/// `Σ_j (a_j − b_j)²`, with independent accumulators so the loop vectorises.
#[inline]
pub(crate) fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        for l in 0..4 {
            let t = a[4 * c + l] - b[4 * c + l];
            acc[l] += t * t;
        }
    }
    let mut tail = 0.0;
    for i in 4 * chunks..n {
        let t = a[i] - b[i];
        tail += t * t;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `Σ_j a_j b_j`, with independent accumulators so the loop vectorises.
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        for l in 0..4 {
            acc[l] += a[4 * c + l] * b[4 * c + l];
        }
    }
    let mut tail = 0.0;
    for i in 4 * chunks..n {
        tail += a[i] * b[i];
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::Kernel;

    #[test]
    fn a_kernels_name_is_its_configuration_spelling() {
        for kernel in [
            Kernel::SquaredExponential,
            Kernel::Matern32,
            Kernel::Matern52,
        ] {
            let spelled = serde_json::to_value(kernel).expect("serialises");
            assert_eq!(spelled, kernel.name());
            let parsed: Kernel = serde_json::from_value(spelled).expect("parses");
            assert_eq!(parsed, kernel);
        }
    }
}
