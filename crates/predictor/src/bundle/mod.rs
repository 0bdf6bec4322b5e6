//! Model bundles (`docs/bundle.md`): `bundle.json` (`metadata`) checked
//! against the gateway's schema (`validate`), `model.onnx` checked against
//! the metadata and compiled (`network`), `golden.json` replayed on every
//! engine (`golden`).

use std::fmt::Display;
use std::path::{Path, PathBuf};

use tactile_signal::Schema;

use crate::error::BundleError;
use tactile_plan::Unsupported;

mod golden;
mod metadata;
mod network;
mod validate;

pub use golden::{Golden, GoldenCase};
pub use metadata::{
    Architecture, BUNDLE_FORMAT_VERSION, BundleMetadata, BundleNormalisation, LstmShape, Training,
};
pub(crate) use network::{Plans, Ports};

/// Which executor runs a bundle's network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// The [`StaticPlan`](tactile_plan::StaticPlan): the decluttered graph with
    /// every buffer and index table fixed at load (the default wherever the
    /// graph compiles).
    StaticPlan,
    /// tract's optimised `SimplePlan`.
    Tract,
}

impl Display for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Engine {
    /// Every engine, the default first.
    pub const ALL: [Engine; 2] = [Engine::StaticPlan, Engine::Tract];

    /// Lower-case name (`static`, `tract`).
    pub fn name(self) -> &'static str {
        match self {
            Engine::StaticPlan => "static",
            Engine::Tract => "tract",
        }
    }
}

/// A validated model bundle: metadata checked against the gateway's schema
/// and against the ONNX model, golden cases reproduced (on every engine
/// that can run it), the network optimised for batch 1 and ready to run.
#[derive(Debug, Clone)]
pub struct Bundle {
    dir: PathBuf,
    metadata: BundleMetadata,
    input_columns: Vec<usize>,
    output_columns: Vec<usize>,
    pub(crate) plans: Plans,
    pub(crate) ports: Ports,
    golden_cases: usize,
}

impl Bundle {
    /// Loads the bundle in `dir` for a gateway whose side has schema `expected`.
    ///
    /// Checks, in order, each failure an error naming the field:
    /// `format_version`; `side` and `schema` (channel names, kinds, axes and
    /// units, in order) against `expected`; `input_channels` and
    /// `output_channels` (qualified names of `expected`'s channels, no
    /// repeats; the outputs cover every channel); `window`, `horizon`,
    /// `lstm`, `outputs` and `normalisation` (lengths, finite, positive
    /// standard deviations); the ONNX model's input and output tensor names,
    /// element types and shapes against the metadata; then runs every
    /// golden case and compares within the bundle's tolerance.
    pub fn load(dir: impl AsRef<Path>, expected: &Schema) -> Result<Bundle, BundleError> {
        let dir = dir.as_ref().to_owned();
        let meta_path = dir.join("bundle.json");
        let metadata = validate::parse_metadata(&meta_path, &validate::read(&meta_path)?)?;
        let (input_columns, output_columns) = validate::check_metadata(&metadata, expected)?;

        let model_path = dir.join("model.onnx");
        let model_bytes = validate::read(&model_path)?;
        let (plans, ports) = network::load_network(&model_path, &model_bytes, &metadata)?;

        let golden_path = dir.join("golden.json");
        let golden: Golden = validate::parse_json(&golden_path, &validate::read(&golden_path)?)?;
        let bundle = Bundle {
            dir,
            metadata,
            input_columns,
            output_columns,
            plans,
            ports,
            golden_cases: golden.cases.len(),
        };
        for engine in Engine::ALL {
            if bundle.runs_on(engine) {
                golden::check_golden(&bundle, &golden, engine)?;
            }
        }
        Ok(bundle)
    }

    /// Reads and parses `dir/bundle.json` alone, without checking it against a
    /// schema or loading the network (what a configuration check needs first).
    pub fn read_metadata(dir: impl AsRef<Path>) -> Result<BundleMetadata, BundleError> {
        let meta_path = dir.as_ref().join("bundle.json");
        validate::parse_metadata(&meta_path, &validate::read(&meta_path)?)
    }

    /// The directory the bundle was loaded from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The validated `bundle.json`.
    pub fn metadata(&self) -> &BundleMetadata {
        &self.metadata
    }

    /// Schema column of each network input, in input order.
    pub fn input_columns(&self) -> &[usize] {
        &self.input_columns
    }

    /// Schema column of each network output, in output order.
    pub fn output_columns(&self) -> &[usize] {
        &self.output_columns
    }

    /// The engine a predictor made from this bundle runs on by default:
    /// [`Engine::StaticPlan`] when the graph compiled to a static plan.
    pub fn engine(&self) -> Engine {
        if self.plans.static_plan.is_ok() {
            Engine::StaticPlan
        } else {
            Engine::Tract
        }
    }

    /// Whether `engine` can run this bundle's network.
    pub fn runs_on(&self, engine: Engine) -> bool {
        engine == Engine::Tract || self.plans.static_plan.is_ok()
    }

    /// Why the network did not compile to a static plan, if it did not.
    pub fn static_plan_refusal(&self) -> Option<&Unsupported> {
        self.plans.static_plan.as_ref().err()
    }

    /// Number of golden cases that were reproduced.
    pub fn golden_cases(&self) -> usize {
        self.golden_cases
    }
}
