use faer::MatRef;
use serde::{Deserialize, Serialize};

use crate::error::GpError;

/// Affine map between target units and the standardised units the GP works in:
/// `y = offset + scale · y_std`, per output column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct OutputScaling {
    offset: Vec<f64>,
    scale: Vec<f64>,
}

impl OutputScaling {
    /// The identity for `outputs` columns (offset 0, scale 1).
    pub fn identity(outputs: usize) -> Self {
        Self {
            offset: vec![0.0; outputs],
            scale: vec![1.0; outputs],
        }
    }

    /// An explicit map.
    ///
    /// # Errors
    /// [`GpError::DimensionMismatch`] when the lengths differ, [`GpError::NonFinite`] for a
    /// non-finite entry, [`GpError::InvalidOption`] for a non-positive scale.
    pub fn new(offset: Vec<f64>, scale: Vec<f64>) -> Result<Self, GpError> {
        if offset.len() != scale.len() {
            return Err(GpError::DimensionMismatch {
                what: "output-scaling scale length",
                expected: offset.len(),
                actual: scale.len(),
            });
        }
        for (row, values) in [&offset, &scale].into_iter().enumerate() {
            if let Some((column, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite())
            {
                return Err(GpError::NonFinite {
                    what: "output scaling (row 0 offset, row 1 scale)",
                    row,
                    column,
                    value,
                });
            }
        }
        if scale.iter().any(|&s| s <= 0.0) {
            return Err(GpError::InvalidOption {
                name: "output-scaling scale",
                reason: "every scale must be > 0",
            });
        }
        Ok(Self { offset, scale })
    }

    /// Per-column mean and population standard deviation of `y` (n × p), as
    /// scikit-learn's `normalize_y=True`: a column with zero spread gets scale 1.
    /// `y` must be finite and have at least one row.
    pub(crate) fn standardise(y: MatRef<'_, f64>) -> Self {
        let n = y.nrows() as f64;
        let mut offset = Vec::with_capacity(y.ncols());
        let mut scale = Vec::with_capacity(y.ncols());
        for j in 0..y.ncols() {
            let col = y.col(j);
            let mean = col.iter().sum::<f64>() / n;
            let var = col.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
            let sd = var.sqrt();
            offset.push(mean);
            scale.push(if sd > 0.0 && sd.is_finite() { sd } else { 1.0 });
        }
        Self { offset, scale }
    }

    /// Number of output columns.
    pub fn outputs(&self) -> usize {
        self.offset.len()
    }

    /// Per-column offsets (target-unit means).
    pub fn offset(&self) -> &[f64] {
        &self.offset
    }

    /// Per-column scales (target-unit standard deviations).
    pub fn scale(&self) -> &[f64] {
        &self.scale
    }
}

/// How targets are mapped to the GP's working units before fitting.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetScaling {
    /// Fit the targets as given (scikit-learn `normalize_y=False`).
    #[default]
    Identity,
    /// Subtract each column's mean and divide by its standard deviation, both taken
    /// from the training targets (scikit-learn `normalize_y=True`).
    Standardise,
    /// Use this map (e.g. statistics frozen at the last refit of an online window).
    Fixed(OutputScaling),
}

impl TargetScaling {
    pub(crate) fn resolve(&self, y: MatRef<'_, f64>) -> Result<OutputScaling, GpError> {
        match self {
            TargetScaling::Identity => Ok(OutputScaling::identity(y.ncols())),
            TargetScaling::Standardise => Ok(OutputScaling::standardise(y)),
            TargetScaling::Fixed(s) => {
                if s.outputs() != y.ncols() {
                    return Err(GpError::DimensionMismatch {
                        what: "output-scaling columns",
                        expected: y.ncols(),
                        actual: s.outputs(),
                    });
                }
                Ok(s.clone())
            }
        }
    }
}
