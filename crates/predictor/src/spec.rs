use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tactile_gp::Kernel;
use tactile_signal::Schema;

use crate::chain::{FallbackChain, VarianceBound};
use crate::error::BuildError;
use crate::extrapolate::{DEFAULT_RESIDUAL_WINDOW, LinearExtrapolation, ZeroOrderHold};
use crate::gp::{GpConfig, GpTarget, OnlineGpPredictor, RefitMode};
use crate::onnx::OnnxPredictor;
use crate::predict::Predictor;
use crate::select::Selection;

// Fields of enum variants cannot take their defaults from an `impl Default`.
fn default_residual_window() -> usize {
    DEFAULT_RESIDUAL_WINDOW
}

/// No uncertainty gate: the largest finite bound (the gate takes finite
/// bounds only), so a member falls through only on an infinite or NaN
/// variance.
fn no_gate() -> VarianceBound {
    VarianceBound::Scalar(f64::MAX)
}

/// A predictor as the gateway's configuration describes it (serde,
/// kebab-case, unknown fields rejected); [`build`] turns it into one.
///
/// ```toml
/// kind = "chain"
/// variance-bound = 0.01            # or one per channel: [0.01, 0.01, ...]; omitted: no gate
/// select = "first"                 # or per channel "lowest-error" / "inverse-error" / "stacked" (half-life = 200)
/// members = [
///   { kind = "onnx", bundle = "models/operator-resnet", optional = true },
///   { kind = "gp", window = 100, refit-every = 10 },
///   { kind = "zoh" },
/// ]
/// ```
///
/// A chain member `{ kind = "onnx", optional = true }` whose bundle
/// directory has no `bundle.json` is left out of the chain (see
/// [`PredictorSpec::absent_bundles`]); without `optional` it is an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    tag = "kind",
    rename_all = "kebab-case",
    rename_all_fields = "kebab-case",
    deny_unknown_fields
)]
#[non_exhaustive]
pub enum PredictorSpec {
    /// [`ZeroOrderHold`].
    Zoh {
        /// Residuals for the innovation variance.
        #[serde(default = "default_residual_window")]
        residual_window: usize,
    },
    /// [`LinearExtrapolation`].
    Linear {
        /// Residuals for the innovation variance.
        #[serde(default = "default_residual_window")]
        residual_window: usize,
    },
    /// [`OnlineGpPredictor`].
    Gp(GpSpec),
    /// [`OnnxPredictor`] on a model bundle directory.
    Onnx {
        /// The bundle directory (relative paths: see [`PredictorSpec::resolve_paths`]).
        bundle: PathBuf,
        /// In a chain, an absent bundle leaves the member out instead of
        /// failing the build.
        #[serde(default)]
        optional: bool,
    },
    /// [`FallbackChain`] over the members, in order of preference.
    Chain {
        /// The members.
        members: Vec<PredictorSpec>,
        /// The uncertainty gate; omitted, none.
        #[serde(default = "no_gate")]
        variance_bound: VarianceBound,
        /// How the published prediction is chosen among the members.
        #[serde(default)]
        select: Selection,
        /// `select = "lowest-error"`, `"inverse-error"` or `"stacked"`: the
        /// half-life of a member's error score, in scored substitutes.
        #[serde(default = "default_half_life")]
        half_life: f64,
    },
}

fn default_half_life() -> f64 {
    DEFAULT_HALF_LIFE
}

/// The default half-life of the online selection's scores: a few
/// hundred substitutes, so a member's score follows a change of regime
/// (free motion to contact) within a second or so of misses at 30 % loss.
pub const DEFAULT_HALF_LIFE: f64 = 200.0;

/// The online GP's settings in a [`PredictorSpec`]; every field is
/// optional, defaults as [`GpConfig::default`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct GpSpec {
    /// Training pairs kept, `n`.
    pub window: usize,
    /// Past samples per feature vector, `W`.
    pub lags: usize,
    /// Feature channels by name (`p_x` or `operator.p_x`); all when empty.
    pub input_channels: Vec<String>,
    /// What the GP regresses: `increment` (the hold as prior mean) or
    /// `level` (the paper's next sample).
    pub target: GpTarget,
    /// Samples between hyperparameter refits.
    pub refit_every: usize,
    /// Where the refit runs.
    pub refit: RefitMode,
    /// Optimiser iterations per refit.
    pub max_iterations: usize,
    /// Covariance family.
    pub kernel: Kernel,
    /// Initial length scale (standardised features).
    pub length_scale: f64,
    /// Initial signal variance (standardised targets).
    pub signal_variance: f64,
    /// Initial noise variance (standardised targets).
    pub noise_variance: f64,
    /// Samples a pair waits before entering the window.
    pub train_lag: usize,
    /// Pairs needed before the first prediction.
    pub min_pairs: usize,
}

impl Default for GpSpec {
    fn default() -> Self {
        let c = GpConfig::default();
        GpSpec {
            window: c.window,
            lags: c.lags,
            input_channels: Vec::new(),
            target: c.target,
            refit_every: c.refit_every,
            refit: c.refit,
            max_iterations: c.optimiser.max_iterations,
            kernel: c.kernel,
            length_scale: c.length_scale,
            signal_variance: c.signal_variance,
            noise_variance: c.noise_variance,
            train_lag: c.train_lag,
            min_pairs: c.min_pairs,
        }
    }
}

impl GpSpec {
    /// Resolves channel names against `schema`.
    pub fn to_config(&self, schema: &Schema) -> Result<GpConfig, BuildError> {
        let mut input_channels = Vec::with_capacity(self.input_channels.len());
        for (i, name) in self.input_channels.iter().enumerate() {
            let column = if name.contains('.') {
                schema.index_of_qualified(name).ok()
            } else {
                schema.index_of(name)
            };
            let column = column.ok_or_else(|| BuildError::Config {
                field: format!("input-channels[{i}]"),
                message: format!(
                    "{name:?} is not a channel of the {} schema ({})",
                    schema.side,
                    schema.names().collect::<Vec<_>>().join(", ")
                ),
            })?;
            input_channels.push(column);
        }
        let mut config = GpConfig {
            window: self.window,
            lags: self.lags,
            input_channels,
            target: self.target,
            refit_every: self.refit_every,
            refit: self.refit,
            kernel: self.kernel,
            length_scale: self.length_scale,
            signal_variance: self.signal_variance,
            noise_variance: self.noise_variance,
            train_lag: self.train_lag,
            min_pairs: self.min_pairs,
            ..GpConfig::default()
        };
        config.optimiser.max_iterations = self.max_iterations;
        Ok(config)
    }
}

impl PredictorSpec {
    /// Makes relative bundle paths relative to `base` (the directory of the
    /// configuration file that holds the spec).
    pub fn resolve_paths(&mut self, base: &Path) {
        match self {
            PredictorSpec::Onnx { bundle, .. } if bundle.is_relative() => {
                *bundle = base.join(&*bundle);
            }
            PredictorSpec::Chain { members, .. } => {
                members.iter_mut().for_each(|m| m.resolve_paths(base));
            }
            _ => {}
        }
    }

    /// The optional bundles that are absent (no `bundle.json`), which
    /// [`build`] leaves out of their chains.
    pub fn absent_bundles(&self) -> Vec<&Path> {
        match self {
            PredictorSpec::Chain { members, .. } => members
                .iter()
                .filter(|m| m.is_absent_bundle())
                .filter_map(|m| match m {
                    PredictorSpec::Onnx { bundle, .. } => Some(bundle.as_path()),
                    _ => None,
                })
                .chain(members.iter().flat_map(PredictorSpec::absent_bundles))
                .collect(),
            _ => Vec::new(),
        }
    }

    fn is_absent_bundle(&self) -> bool {
        matches!(self, PredictorSpec::Onnx { bundle, optional: true } if !bundle.join("bundle.json").is_file())
    }

    /// That every present bundle was trained at `rate_hz` (the gateway's
    /// sample rate): a network's window and horizon count samples, so a
    /// bundle trained at 500 Hz would predict 20 ms ahead where 10 were asked.
    /// Rates within one part in 10^6 agree (a period in whole µs or ns).
    pub fn check_sample_rate(&self, rate_hz: f64) -> Result<(), BuildError> {
        self.check_rate_at(rate_hz, "")
    }

    fn check_rate_at(&self, rate_hz: f64, prefix: &str) -> Result<(), BuildError> {
        match self {
            PredictorSpec::Onnx { bundle, .. } if !self.is_absent_bundle() => {
                let at = |source| BuildError::BundleAt {
                    field: format!("{prefix}bundle"),
                    source,
                };
                let found = crate::Bundle::read_metadata(bundle)
                    .map_err(at)?
                    .sample_rate_hz;
                if (found - rate_hz).abs() > 1e-6 * rate_hz {
                    return Err(at(crate::BundleError::Mismatch {
                        field: "sample_rate_hz".into(),
                        expected: format!("{rate_hz} Hz (the gateway's sample period)"),
                        found: format!("{found} Hz"),
                    }));
                }
                Ok(())
            }
            PredictorSpec::Chain { members, .. } => {
                for (i, member) in members.iter().enumerate() {
                    member.check_rate_at(rate_hz, &format!("{prefix}members[{i}]."))?;
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// Everything [`build`] checks except a present bundle's content: the
    /// fields, the chains, the gates, the GP's channels, and that a required
    /// bundle is there. Cheap: no network is loaded and no thread started.
    pub fn check(&self, schema: &Schema) -> Result<(), BuildError> {
        build_at(self, schema, "", Load::Check).map(drop)
    }
}

/// What [`build_at`] does with the parts that are expensive to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Load {
    /// Builds everything.
    All,
    /// Stands a hold in for present bundles and GPs after checking their
    /// settings.
    Check,
}

/// Prefixes the field a configuration error names with `prefix`.
fn within(prefix: &str, error: BuildError) -> BuildError {
    match error {
        BuildError::Config { field, message } => BuildError::Config {
            field: format!("{prefix}{field}"),
            message,
        },
        BuildError::Bundle(source) => BuildError::BundleAt {
            field: format!("{prefix}bundle"),
            source,
        },
        other => other,
    }
}

/// Builds the predictor `spec` describes for a side with `schema`; errors
/// name the field (`members[0].bundle`, `variance-bound[3]`, ...).
pub fn build(spec: &PredictorSpec, schema: &Schema) -> Result<Box<dyn Predictor>, BuildError> {
    build_at(spec, schema, "", Load::All)
}

fn build_at(
    spec: &PredictorSpec,
    schema: &Schema,
    prefix: &str,
    load: Load,
) -> Result<Box<dyn Predictor>, BuildError> {
    let channels = schema.len();
    let stand_in = || -> Result<Box<dyn Predictor>, BuildError> {
        Ok(Box::new(ZeroOrderHold::new(
            channels,
            DEFAULT_RESIDUAL_WINDOW,
        )?))
    };
    let built: Result<Box<dyn Predictor>, BuildError> = match spec {
        PredictorSpec::Zoh { residual_window } => {
            ZeroOrderHold::new(channels, *residual_window).map(|p| Box::new(p) as _)
        }
        PredictorSpec::Linear { residual_window } => {
            LinearExtrapolation::new(channels, *residual_window).map(|p| Box::new(p) as _)
        }
        PredictorSpec::Gp(gp) => gp.to_config(schema).and_then(|config| match load {
            Load::All => OnlineGpPredictor::new(channels, config).map(|p| Box::new(p) as _),
            Load::Check => stand_in(),
        }),
        PredictorSpec::Onnx { bundle, .. } => {
            if load == Load::Check && bundle.join("bundle.json").is_file() {
                stand_in()
            } else {
                OnnxPredictor::load(bundle, schema).map(|p| Box::new(p) as _)
            }
        }
        PredictorSpec::Chain {
            members,
            variance_bound,
            select,
            half_life,
        } => {
            let mut built = Vec::with_capacity(members.len());
            for (i, member) in members.iter().enumerate() {
                if !member.is_absent_bundle() {
                    built.push(build_at(
                        member,
                        schema,
                        &format!("{prefix}members[{i}]."),
                        load,
                    )?);
                }
            }
            return FallbackChain::new(built, variance_bound.clone())
                .and_then(|chain| chain.with_selection(*select, *half_life))
                .map(|p| Box::new(p) as _)
                .map_err(|e| within(prefix, e));
        }
    };
    built.map_err(|e| within(prefix, e))
}

#[cfg(test)]
mod tests {
    use tactile_signal::Side;

    use super::*;

    fn parse(text: &str) -> PredictorSpec {
        toml::from_str(text).expect("spec")
    }

    const ABSENT_FIRST: &str = r#"
        kind = "chain"
        members = [
            { kind = "onnx", bundle = "/nonexistent/bundle", optional = true },
            { kind = "linear" },
            { kind = "zoh" },
        ]
    "#;

    #[test]
    fn an_absent_optional_bundle_is_left_out_of_its_chain() {
        let spec = parse(ABSENT_FIRST);
        assert_eq!(spec.absent_bundles(), [Path::new("/nonexistent/bundle")]);
        let schema = Schema::one_dof(Side::Operator);
        spec.check(&schema).expect("check");
        let p = build(&spec, &schema).expect("build");
        assert_eq!(p.id(), tactile_signal::PredictorId::Linear);
    }

    #[test]
    fn an_absent_required_bundle_fails_check_and_build_naming_the_member() {
        let spec = parse(&ABSENT_FIRST.replace(", optional = true", ""));
        assert!(spec.absent_bundles().is_empty());
        let schema = Schema::one_dof(Side::Operator);
        for result in [spec.check(&schema), build(&spec, &schema).map(drop)] {
            match result {
                Err(BuildError::BundleAt { field, .. }) => assert_eq!(field, "members[0].bundle"),
                other => panic!("expected the bundle named, got {other:?}"),
            }
        }
    }

    #[test]
    fn later_members_keep_their_index_when_a_bundle_is_left_out() {
        let spec = parse(&ABSENT_FIRST.replace(
            "{ kind = \"linear\" }",
            "{ kind = \"gp\", input-channels = [\"q\"] }",
        ));
        let schema = Schema::one_dof(Side::Operator);
        match spec.check(&schema) {
            Err(BuildError::Config { field, .. }) => {
                assert_eq!(field, "members[1].input-channels[0]");
            }
            other => panic!("expected the GP's channel named, got {other:?}"),
        }
    }

    #[test]
    fn check_refuses_what_build_refuses_about_the_gate() {
        let spec = parse("kind = \"chain\"\nvariance-bound = -1.0\nmembers = [{ kind = \"zoh\" }]");
        let schema = Schema::one_dof(Side::Robot);
        assert!(matches!(
            spec.check(&schema),
            Err(BuildError::Config { ref field, .. }) if field == "variance-bound"
        ));
    }

    #[test]
    fn a_chain_without_a_bound_has_no_gate() {
        let spec = parse("kind = \"chain\"\nmembers = [{ kind = \"zoh\" }]");
        assert!(matches!(
            spec,
            PredictorSpec::Chain { variance_bound: VarianceBound::Scalar(b), .. } if b == f64::MAX
        ));
    }
}
