/// A configuration value is out of its domain, or a configuration file cannot
/// be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImpairmentError {
    /// A parameter is outside its domain; `field` is its dotted TOML path.
    #[error("impairment parameter `{field}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Dotted path of the parameter, e.g. `loss.p-good-to-bad`.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the domain is.
        reason: &'static str,
    },
    /// The TOML text does not describe an impairment configuration.
    #[error("invalid impairment configuration in {origin}")]
    Toml {
        /// Where the text came from (a path, or `<string>`).
        origin: String,
        /// The parser's diagnostic, with line and column.
        #[source]
        source: toml::de::Error,
    },
    /// A configuration file cannot be read.
    #[error("cannot read impairment configuration {path}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The sample period of a schedule is zero.
    #[error("sample period must be positive, got 0 ns")]
    ZeroPeriod,
}
