use thiserror::Error;

/// Everything that can go wrong when fitting, updating or querying a Gaussian process.
///
/// Every variant names the offending quantity so that a caller can report it without
/// re-deriving context.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[non_exhaustive]
pub enum GpError {
    /// Fitting needs at least one training sample.
    #[error("the training set is empty")]
    EmptyTrainingSet,

    /// A matrix, vector or slice has the wrong length along one axis.
    #[error("dimension mismatch in {what}: expected {expected}, got {actual}")]
    DimensionMismatch {
        /// Which argument and axis, e.g. `"targets rows"`.
        what: &'static str,
        /// The size the model requires.
        expected: usize,
        /// The size that was passed.
        actual: usize,
    },

    /// An input or target holds NaN or an infinity.
    #[error("{what} holds the non-finite value {value} at row {row}, column {column}")]
    NonFinite {
        /// Which argument, e.g. `"training inputs"`.
        what: &'static str,
        /// Row (sample) index.
        row: usize,
        /// Column (feature or output) index.
        column: usize,
        /// The offending value.
        value: f64,
    },

    /// A hyperparameter is outside its domain (non-finite, non-positive, wrong count).
    #[error("invalid hyperparameter {name}[{index}] = {value}: {reason}")]
    InvalidHyperparameter {
        /// `"signal-variance"`, `"noise-variance"` or `"length-scales"`.
        name: &'static str,
        /// Position inside the hyperparameter (0 for scalars).
        index: usize,
        /// The offending value.
        value: f64,
        /// What the value must satisfy.
        reason: &'static str,
    },

    /// An option (bounds, capacity, iteration count) is outside its domain.
    #[error("invalid option {name}: {reason}")]
    InvalidOption {
        /// The option's name.
        name: &'static str,
        /// What the option must satisfy.
        reason: &'static str,
    },

    /// `K + (sigma_n^2 + jitter) I` has a non-positive pivot even after the largest
    /// jitter the policy allows.
    #[error(
        "the kernel matrix is not positive definite: pivot {index} is not positive \
         (jitter {jitter:e} added to the diagonal)"
    )]
    NotPositiveDefinite {
        /// Index of the first non-positive pivot of the Cholesky factorisation.
        index: usize,
        /// The largest jitter that was tried.
        jitter: f64,
    },

    /// A sample handle does not (or no longer) refer to a sample in the window.
    #[error("sample {id} is not in the window (it holds samples {oldest}..{next})")]
    UnknownSample {
        /// The handle that was passed.
        id: u64,
        /// Handle of the oldest sample still in the window.
        oldest: u64,
        /// Handle the next pushed sample will get.
        next: u64,
    },

    /// Every start of the hyperparameter optimisation hit a non-finite likelihood.
    #[error(
        "hyperparameter optimisation failed: none of the {starts} starts had a finite likelihood"
    )]
    OptimisationFailed {
        /// How many starts were tried.
        starts: usize,
    },
}
