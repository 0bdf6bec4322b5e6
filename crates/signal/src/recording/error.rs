use std::path::PathBuf;

use crate::wire::WireError;

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The file could not be created, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP writer or reader failed.
    #[error("{}: MCAP: {source}", path.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "recording".into()))]
    Mcap {
        /// The file, when known.
        path: Option<PathBuf>,
        /// The mcap crate's error.
        source: mcap::McapError,
    },
    /// A record claims more bytes than its uncompressed chunk or the file
    /// has left: the file is damaged (checked before the mcap reader, which
    /// does not check it).
    #[error("{}: the record at byte {offset} overruns its chunk or the file", path.display())]
    Overrun {
        /// The file.
        path: PathBuf,
        /// File offset of the (chunk) record.
        offset: usize,
    },
    /// A layout topic uses an unexpected message encoding.
    #[error("{}: topic {topic} has message encoding {found:?}", path.display())]
    WrongEncoding {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: &'static str,
        /// The encoding found.
        found: String,
    },
    /// A sample message is not [`SAMPLE_SIZE`](crate::SAMPLE_SIZE) bytes.
    #[error("{}: {topic} message {index}: {source}", path.display())]
    BadSample {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: &'static str,
        /// 0-based message index within the topic.
        index: usize,
        /// The decoding error.
        source: WireError,
    },
    /// A JSON message could not be encoded or decoded.
    #[error("{topic} message {index}: {source}")]
    Json {
        /// The topic.
        topic: &'static str,
        /// 0-based message index within the topic.
        index: usize,
        /// The JSON error.
        source: serde_json::Error,
    },
    /// A sample failed validation while building a trace.
    #[error("{topic} message {index}: {reject}")]
    InvalidSample {
        /// The topic.
        topic: &'static str,
        /// 0-based message index within the topic.
        index: usize,
        /// Why.
        reject: crate::wire::Reject,
    },
    /// Sequence numbers skip while building a trace.
    #[error("{topic} message {index}: sequence {found}, expected {expected}")]
    SequenceGap {
        /// The topic.
        topic: &'static str,
        /// 0-based message index within the topic.
        index: usize,
        /// The next sequence expected.
        expected: u64,
        /// The sequence found.
        found: u64,
    },
    /// No rate was given and the topic has no two consecutive samples with
    /// increasing time stamps to take it from.
    #[error("{topic}: no rate given and too few consecutive samples to measure it")]
    NoRate {
        /// The topic.
        topic: &'static str,
    },
    /// The samples do not form a valid trace.
    #[error(transparent)]
    Trace(#[from] crate::trace::TraceError),
}
