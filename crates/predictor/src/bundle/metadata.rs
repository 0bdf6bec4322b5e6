//! The serde form of `bundle.json` (`docs/bundle.md`).

use serde::{Deserialize, Serialize};
use tactile_signal::{Normalisation, Schema, Side};

/// The bundle format version this crate reads (`docs/bundle.md`).
pub const BUNDLE_FORMAT_VERSION: u64 = 1;

/// The network family of a bundle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Architecture {
    /// Fully connected network on a window.
    Fc,
    /// Residual MLP on a window.
    Resnet,
    /// LSTM, one time step per call, state carried explicitly.
    Lstm,
}

impl Architecture {
    /// Whether the network sees a window of samples per call (FC, ResNet)
    /// rather than one step with explicit state (LSTM).
    pub fn is_windowed(self) -> bool {
        !matches!(self, Architecture::Lstm)
    }
}

/// The training split's normalisation of the network's inputs and of its
/// outputs (`bundle.json: normalisation`): the network sees
/// `(x − input.mean) / input.std` per input channel and its outputs are
/// de-normalised as `y = output.mean + output.std · μ`,
/// `var(y) = output.std² · exp(log_var)` per output channel.
///
/// Each half is the signal crate's per-channel [`Normalisation`], fitted on
/// the training split; on disk the two are flattened into `input_mean`,
/// `input_std`, `output_mean`, `output_std`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "FlatNormalisation", into = "FlatNormalisation")]
pub struct BundleNormalisation {
    /// Per input channel, in input order.
    pub input: Normalisation,
    /// Per output channel, in output order.
    pub output: Normalisation,
}

/// [`BundleNormalisation`] as `bundle.json` spells it.
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FlatNormalisation {
    input_mean: Vec<f64>,
    input_std: Vec<f64>,
    output_mean: Vec<f64>,
    output_std: Vec<f64>,
}

impl From<FlatNormalisation> for BundleNormalisation {
    fn from(flat: FlatNormalisation) -> Self {
        BundleNormalisation {
            input: Normalisation {
                mean: flat.input_mean,
                std: flat.input_std,
            },
            output: Normalisation {
                mean: flat.output_mean,
                std: flat.output_std,
            },
        }
    }
}

impl From<BundleNormalisation> for FlatNormalisation {
    fn from(n: BundleNormalisation) -> Self {
        FlatNormalisation {
            input_mean: n.input.mean,
            input_std: n.input.std,
            output_mean: n.output.mean,
            output_std: n.output.std,
        }
    }
}

/// Shape of the LSTM's state (`bundle.json: lstm`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LstmShape {
    /// Stacked layers.
    pub layers: usize,
    /// Hidden units per layer.
    pub hidden: usize,
}

/// Provenance of the network (`bundle.json: training`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Training {
    /// `sha256:<hex>` of the training split's float64 bytes.
    pub data_digest: String,
    /// The training method: `gp-sfv`, `gp-nn`, `lefo` as the paper states them, `gp-sfv+`,
    /// `gp-nn+`, `lefo+` with our improvements, or `lefo-sfv` (informational: the loader
    /// does not act on it).
    pub method: String,
    /// The command that regenerates the bundle.
    pub command: String,
    /// Training seed.
    pub seed: u64,
}

/// The contents of `bundle.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BundleMetadata {
    /// Always [`BUNDLE_FORMAT_VERSION`] once loaded.
    pub format_version: u64,
    /// Network family.
    pub architecture: Architecture,
    /// Side whose channels the network predicts.
    pub side: Side,
    /// The side's channel schema.
    pub schema: Schema,
    /// Samples per second the network was trained at: its window and horizon
    /// count samples, so it only means what it learnt at this rate.
    pub sample_rate_hz: f64,
    /// Qualified names (`operator.p_x`) of the input channels, in input order.
    pub input_channels: Vec<String>,
    /// Qualified names of the predicted channels, in output order.
    pub output_channels: Vec<String>,
    /// Past samples per call (1 for the streaming LSTM).
    pub window: usize,
    /// Future samples predicted per call.
    pub horizon: usize,
    /// Normalisation statistics.
    pub normalisation: BundleNormalisation,
    /// Meaning of the output tensors; `mean_log_variance`.
    pub outputs: String,
    /// LSTM state shape; present exactly for `architecture = "lstm"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lstm: Option<LstmShape>,
    /// Provenance.
    pub training: Training,
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn normalisation(channels: usize) -> impl Strategy<Value = Normalisation> {
        let values = || proptest::collection::vec(-1e3f64..1e3, channels);
        (values(), values()).prop_map(|(mean, std)| Normalisation { mean, std })
    }

    proptest! {
        /// On disk the two halves are the four flat arrays of
        /// `docs/bundle.md`, and reading them back gives the same halves.
        #[test]
        fn normalisation_round_trips_through_the_flat_json_form(
            (input, output) in (1usize..8, 1usize..8)
                .prop_flat_map(|(i, o)| (normalisation(i), normalisation(o))),
        ) {
            let n = BundleNormalisation { input, output };
            let json = serde_json::to_value(&n).unwrap();
            prop_assert_eq!(&json["input_mean"], &serde_json::json!(n.input.mean));
            prop_assert_eq!(&json["input_std"], &serde_json::json!(n.input.std));
            prop_assert_eq!(&json["output_mean"], &serde_json::json!(n.output.mean));
            prop_assert_eq!(&json["output_std"], &serde_json::json!(n.output.std));
            let back: BundleNormalisation = serde_json::from_value(json).unwrap();
            prop_assert_eq!(back, n);
        }
    }

    #[test]
    fn an_unknown_normalisation_field_is_rejected_by_name() {
        let json = r#"{"input_mean": [0], "input_std": [1], "output_mean": [0],
                       "output_std": [1], "output_scale": [1]}"#;
        let err = serde_json::from_str::<BundleNormalisation>(json).unwrap_err();
        assert!(err.to_string().contains("output_scale"), "{err}");
    }
}
