//! Turns a direction's resolved [`PredictorPlan`] into a running predictor
//! from `tactile-predictor`: a [`FallbackChain`](tactile_predictor::FallbackChain)
//! over the bundle's network (when present), then the configured fallbacks.

use crate::config::{PredictorChoice, PredictorPlan};
use tactile_predictor::{Predictor, PredictorSpec, VarianceBound};
use tactile_signal::Schema;

/// A predictor plan could not be built (a bundle that fails validation, or
/// its golden replay, most often).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// The chain for `side` was refused; `source` names the member and field.
    #[error("the {side} predictor: {source}")]
    Predictor {
        /// The side whose chain failed.
        side: String,
        /// What the predictor crate said, naming the field (boxed: it is
        /// the largest error and this one travels up the gateway's results).
        #[source]
        source: Box<tactile_predictor::BuildError>,
    },
}

/// The predictor spec a plan stands for: the bundle's network (when the
/// plan has one), then the fallbacks, behind one uncertainty gate.
pub fn spec(plan: &PredictorPlan) -> PredictorSpec {
    let members = plan
        .chain
        .iter()
        .map(|choice| match choice {
            PredictorChoice::Bundle(dir) => PredictorSpec::Onnx {
                bundle: dir.clone(),
            },
            PredictorChoice::Gp(gp) => PredictorSpec::Gp(gp.clone()),
            PredictorChoice::Linear => PredictorSpec::Linear {
                residual_window: tactile_predictor::DEFAULT_RESIDUAL_WINDOW,
            },
            PredictorChoice::Zoh => PredictorSpec::Zoh {
                residual_window: tactile_predictor::DEFAULT_RESIDUAL_WINDOW,
            },
        })
        .collect();
    // "No gate" (an infinite bound in the config) is the largest finite
    // bound: the chain's gate takes finite bounds only.
    let bound = if plan.variance_bound.is_finite() {
        plan.variance_bound
    } else {
        f64::MAX
    };
    PredictorSpec::Chain {
        members,
        variance_bound: VarianceBound::Scalar(bound),
    }
}

/// Builds the predictor a direction substitutes with.
pub fn build(plan: &PredictorPlan, schema: &Schema) -> Result<Box<dyn Predictor>, BuildError> {
    tactile_predictor::build(&spec(plan), schema).map_err(|source| BuildError::Predictor {
        side: schema.side.name().to_owned(),
        source: Box::new(source),
    })
}
