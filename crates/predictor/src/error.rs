use std::path::PathBuf;

use tactile_gp::GpError;

use crate::bundle::Engine;

/// Why a prediction, an observation or a correction was refused.
///
/// The error of the per-sample path (`observe`, `predict_next`,
/// `forecast`, `correct`, `prepare`): `Copy` and free of strings, so that
/// refusing a sample at the deadline allocates nothing. Every variant names
/// the value that is wrong; none of them leaves the predictor in a
/// half-updated state: a refused call changes nothing.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PredictError {
    /// A sample has a different number of values than the predictor's side has channels.
    #[error("sample has {found} values, the predictor's schema has {expected} channels")]
    ChannelCount {
        /// Channels of the side.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// An output buffer is shorter than the prediction it must hold.
    #[error("output buffer `{buffer}` holds {found} values, {needed} are needed")]
    BufferTooSmall {
        /// `mean` or `variance`.
        buffer: &'static str,
        /// Values the call writes.
        needed: usize,
        /// Length of the buffer given.
        found: usize,
    },
    /// A sample value is NaN or infinite.
    #[error("sample {seq}: channel {channel} is not finite ({value})")]
    NonFinite {
        /// Sequence number of the sample.
        seq: u64,
        /// Column index of the channel.
        channel: usize,
        /// The value.
        value: f64,
    },
    /// A prediction's mean or variance is NaN or infinite: the predictor's
    /// output is refused as a whole (a chain falls through to its next member).
    #[error("predicted {output} of channel {channel} is not finite ({value})")]
    NonFiniteOutput {
        /// `mean` or `variance`.
        output: &'static str,
        /// Column index of the channel.
        channel: usize,
        /// The value.
        value: f64,
    },
    /// `observe`/`predict_next` skipped sequence numbers: every sample after
    /// the first must be observed or predicted, in order.
    #[error("sequence gap: expected sample {expected}, got {found}")]
    SequenceGap {
        /// The sequence number right after the history.
        expected: u64,
        /// The sequence number given.
        found: u64,
    },
    /// `observe`/`predict_next` for a sample already in the history (a
    /// duplicate or a reordered sample; a late one goes to `correct`).
    #[error(
        "stale sequence: expected sample {expected}, got {found} (late samples go to `correct`)"
    )]
    StaleSequence {
        /// The sequence number right after the history.
        expected: u64,
        /// The sequence number given.
        found: u64,
    },
    /// A sequence number above [`MAX_SEQUENCE`](tactile_signal::MAX_SEQUENCE),
    /// which no valid sample carries: the history could not count past it.
    #[error("sequence number {seq} is above the largest a sample carries ({max})")]
    SequenceTooLarge {
        /// The sequence number given.
        seq: u64,
        /// [`MAX_SEQUENCE`](tactile_signal::MAX_SEQUENCE).
        max: u64,
    },
    /// `correct` for a sample that has been neither observed nor predicted.
    #[error("cannot correct sample {seq}: the history ends before it (next expected {next})")]
    CorrectionAhead {
        /// The sequence number given.
        seq: u64,
        /// The sequence number right after the history.
        next: u64,
    },
    /// `correct` for a sample that was observed, not predicted.
    #[error("cannot correct sample {seq}: it was observed, not predicted")]
    NotProvisional {
        /// The sequence number given.
        seq: u64,
    },
    /// Too few samples in the history for this predictor.
    #[error("{predictor} needs {needed} samples of history, it has {have}")]
    NotEnoughHistory {
        /// The predictor.
        predictor: &'static str,
        /// Samples it needs.
        needed: usize,
        /// Samples it has.
        have: usize,
    },
    /// A network run failed.
    #[error("ONNX inference on the {engine} engine failed: {fault}")]
    Inference {
        /// The engine that ran the network.
        engine: Engine,
        /// What went wrong.
        fault: InferenceFault,
    },
    /// The Gaussian process failed (a non-positive-definite update, a
    /// prediction at features of the wrong size).
    #[error("Gaussian process: {0}")]
    Gp(#[from] GpError),
}

/// What went wrong in a network run ([`PredictError::Inference`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum InferenceFault {
    /// The engine refused to run the graph on the staged inputs (when the
    /// bundle's golden cases are replayed, [`BundleError::Onnx`] carries
    /// the engine's own message).
    #[error("the engine refused to run the graph")]
    Run,
    /// An output the bundle names is missing or not a plain float32 tensor.
    #[error("output {port} is missing or not a plain float32 tensor")]
    Output {
        /// Position among the model's outputs.
        port: usize,
    },
    /// The rows given do not fill the network's input exactly.
    #[error("{found} input rows, the network takes {expected}")]
    InputRows {
        /// Rows the input tensor holds.
        expected: usize,
        /// Rows given.
        found: usize,
    },
    /// The outputs hold a different number of values than `horizon × n_out`.
    #[error("the outputs hold {found} values, {expected} expected")]
    OutputLength {
        /// `horizon × n_out`.
        expected: usize,
        /// Values in the `mean` output.
        found: usize,
    },
    /// No forecast is stored for the anchor of the next prediction (the
    /// LSTM stores one as each sample is fed).
    #[error("no forecast stored at anchor sample {seq}")]
    MissingForecast {
        /// Sequence number of the anchor.
        seq: u64,
    },
    /// No LSTM state is saved before a corrected sample, so the history
    /// after it cannot be replayed.
    #[error("no LSTM state saved before sample {seq}")]
    MissingState {
        /// Sequence number of the corrected sample.
        seq: u64,
    },
}

/// Why a predictor could not be built from its specification or
/// constructor arguments.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// A specification field or constructor argument is invalid.
    #[error("invalid predictor configuration `{field}`: {message}")]
    Config {
        /// The field, as a path such as `members[1].window`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A model bundle could not be loaded.
    #[error(transparent)]
    Bundle(#[from] BundleError),
    /// The bundle a specification names at `field` was rejected.
    #[error("predictor configuration `{field}`: {source}")]
    BundleAt {
        /// The field, as a path such as `members[0].bundle`.
        field: String,
        /// Why the bundle was rejected.
        source: BundleError,
    },
    /// The bundle's network cannot run on the engine asked for
    /// ([`Bundle::runs_on`](crate::Bundle::runs_on)).
    #[error("the bundle's network cannot run on the {engine} engine: {message}")]
    Engine {
        /// The engine asked for.
        engine: Engine,
        /// Why: the static plan's refusal, or tract's error chain.
        message: String,
    },
    /// The Gaussian process refused its initial window.
    #[error("Gaussian process: {0}")]
    Gp(#[from] GpError),
}

/// Why a model bundle (see `docs/bundle.md`) was rejected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BundleError {
    /// A bundle file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A JSON file is malformed or a field is missing, unknown or mistyped.
    #[error("invalid JSON in {}: {message}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's message (field, line, column).
        message: String,
    },
    /// `format_version` is not one this loader understands.
    #[error("bundle field `format_version` = {found}: this loader reads version {supported}")]
    UnsupportedVersion {
        /// The version in `bundle.json`.
        found: u64,
        /// The version this loader reads.
        supported: u64,
    },
    /// A field disagrees with the gateway's configuration or with the model.
    #[error("bundle field `{field}`: expected {expected}, found {found}")]
    Mismatch {
        /// The field, e.g. `input_channels[3]` or `model.onnx:output[mean].shape`.
        field: String,
        /// What the configuration or the rest of the bundle requires.
        expected: String,
        /// What the bundle has.
        found: String,
    },
    /// A field has a value that is invalid on its own.
    #[error("bundle field `{field}`: {message}")]
    Invalid {
        /// The field.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// `model.onnx` is not a loadable ONNX model.
    #[error("cannot load ONNX model {}: {message}", path.display())]
    Onnx {
        /// The model file.
        path: PathBuf,
        /// tract's error chain.
        message: String,
    },
    /// A golden case was not reproduced within the bundle's tolerance.
    #[error(
        "golden.json: cases[{case}].{output}[{step}][{channel}]: expected {expected}, computed {found} on the {engine} engine (tolerance {tolerance})"
    )]
    Golden {
        /// The engine that computed it.
        engine: Engine,
        /// Case index.
        case: usize,
        /// `mean` or `variance`.
        output: &'static str,
        /// Horizon step.
        step: usize,
        /// Output channel index.
        channel: usize,
        /// The value in `golden.json`.
        expected: f64,
        /// The value this loader computed.
        found: f64,
        /// The bundle's tolerance, relative to `max(1, |expected|)`.
        tolerance: f64,
    },
}

pub(crate) fn tract_message(error: &tract_onnx::prelude::TractError) -> String {
    format!("{error:#}")
}
