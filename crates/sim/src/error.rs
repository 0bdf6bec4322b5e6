use tactile_signal::{FormatError, TraceError};

use crate::Task;

/// Why a simulation could not run or its output could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A parameter is outside its domain; `field` is its dotted TOML path.
    #[error("simulator parameter `{field}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Dotted path, e.g. `robot.kp-n-per-m`.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the domain is.
        reason: &'static str,
    },
    /// The requested duration is not a finite positive number of seconds.
    #[error("simulation duration must be finite and positive, got {seconds} s")]
    InvalidDuration {
        /// The requested duration.
        seconds: f64,
    },
    /// The TOML text does not describe a simulator configuration.
    #[error("invalid simulator configuration in {origin}")]
    Toml {
        /// Where the text came from (a path, or `<string>`).
        origin: String,
        /// The parser's diagnostic, with line and column.
        #[source]
        source: toml::de::Error,
    },
    /// A configuration file cannot be read.
    #[error("cannot read simulator configuration {path}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The output could not be assembled into a trace pair.
    #[error("assembling the simulated traces")]
    Trace(#[from] TraceError),
    /// A simulated trace could not be written.
    #[error(transparent)]
    Format(#[from] FormatError),
    /// The closed loop diverged (the robot left the workspace by more than a
    /// metre or a state became non-finite): the gains, delay and stiffness
    /// chosen make the teleoperator unstable.
    #[error("the {task} loop went unstable at t = {time_s:.3} s (try a smaller delay or gain)")]
    Unstable {
        /// The task being simulated.
        task: Task,
        /// When it was detected.
        time_s: f64,
    },
}
