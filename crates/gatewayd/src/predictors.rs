//! Builds a direction's predictor from its [`DirectionConfig`]: the
//! predictor crate's [`PredictorSpec`](tactile_predictor::PredictorSpec) as
//! configured, an absent optional bundle left out with a warning.

use crate::config::DirectionConfig;
use tactile_predictor::Predictor;

/// A predictor could not be built (a bundle that fails validation, or
/// its golden replay, most often).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ChainError {
    /// The chain of `<side>.predictor` was refused; `source` names the
    /// member and field within it.
    #[error("`{side}.predictor`: {source}")]
    Predictor {
        /// The side whose chain failed.
        side: String,
        /// What the predictor crate said, naming the field (boxed: it is
        /// the largest error and this one travels up the gateway's results).
        #[source]
        source: Box<tactile_predictor::BuildError>,
    },
}

/// Builds the predictor a direction substitutes with; every bundle is read
/// from disk again, so a reload picks up a replaced bundle.
pub fn build(direction: &DirectionConfig) -> Result<Box<dyn Predictor>, ChainError> {
    let schema = &direction.params.schema;
    for bundle in direction.predictor.absent_bundles() {
        tracing::warn!(
            side = schema.side.name(),
            bundle = %bundle.display(),
            "optional model bundle not found; the chain runs without it"
        );
    }
    let refused = |source| ChainError::Predictor {
        side: schema.side.name().to_owned(),
        source: Box::new(source),
    };
    let rate_hz = 1e9 / direction.params.stream.period_ns as f64;
    direction
        .predictor
        .check_sample_rate(rate_hz)
        .map_err(refused)?;
    tactile_predictor::build(&direction.predictor, schema).map_err(refused)
}
