use crate::config::{PredictorChoice, PredictorPlan};
use tactile_signal::Schema;

use crate::interim::{Extrapolator, Predictor};

/// A predictor plan could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// A chain member is not available in this build.
    #[error("predictor `{member}` of the {side} chain: {message}")]
    Unavailable {
        /// The side.
        side: String,
        /// The member.
        member: String,
        /// Why.
        message: String,
    },
}

/// Builds the predictor a direction substitutes with.
pub fn build(plan: &PredictorPlan, schema: &Schema) -> Result<Box<dyn Predictor>, BuildError> {
    let side = schema.side.name().to_owned();
    let n = schema.len();
    // INTERIM: until tactile-predictor lands, only the extrapolators exist
    // here, and a chain is represented by its first buildable member.
    for choice in &plan.chain {
        match choice {
            PredictorChoice::Zoh => return Ok(Box::new(Extrapolator::new(n, false))),
            PredictorChoice::Linear => return Ok(Box::new(Extrapolator::new(n, true))),
            PredictorChoice::Gp | PredictorChoice::Bundle(_) => {}
        }
    }
    Err(BuildError::Unavailable {
        side,
        member: format!("{:?}", plan.chain.first()),
        message: "not available in this build".into(),
    })
}
