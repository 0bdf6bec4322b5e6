//! The fuzz targets of tactile, as plain functions on stable Rust.
//!
//! Each `pub fn <target>(data: &[u8])` decodes arbitrary bytes into the
//! input of one parser or state machine, runs it, and panics when an
//! invariant fails; it returns quietly when the input is merely refused.
//! `fuzz/fuzz_targets/<target>.rs` hands libFuzzer's bytes to it (nightly,
//! `cargo fuzz`), and `tests/corpus.rs` replays the committed corpus
//! `fuzz/corpus/<target>/` through it on stable, so CI catches a regression
//! without a fuzzer.
//!
//! | target          | input                                   | asserts beyond "no panic" |
//! |-----------------|-----------------------------------------|---------------------------|
//! | `wire`          | 288 wire bytes (any length)             | decode only at 288 bytes; re-encoding is bit-exact; a sample that validates is finite, within its channel limits, known side, flags and predictor |
//! | `config`        | TOML text                               | a resolved config's directions are consistent and a `Direction` builds from each |
//! | `iotactilesim`, `delimited`, `npy` | one trace file       | a trace read has whole, finite rows and a positive rate |
//! | `client_server` | two CSV files split at the first NUL    | as above, both sides the same length |
//! | `recording`     | an MCAP file                            | a topic's uniform trace has one whole, finite row per message; its received trace accounts for at most the topic's messages, gaps ascending inside it |
//! | `bundle`        | `bundle.json`, NUL, `golden.json`       | no panic in the metadata parse, its schema checks, or the golden parse |
//! | `direction`     | config knobs, a scripted predictor, arrivals and clock ticks | see [`direction`] |
//!
//! ```
//! // The corpus replay in miniature: a valid encoded sample goes through.
//! let sample = tactile_signal::Sample::default();
//! tactile_fuzzing::wire(&sample.to_le_bytes());
//! ```
#![deny(missing_docs)]
#![forbid(unsafe_code)]

mod bundle;
mod config;
mod direction;
mod formats;
mod recording;
mod scratch;
mod wire;

pub use bundle::bundle;
pub use config::config;
pub use direction::direction;
pub use formats::{client_server, delimited, iotactilesim, npy};
pub use recording::recording;
pub use wire::wire;

/// A fuzz target: panics when an invariant fails.
pub type Target = fn(&[u8]);

/// Every target by name, as `fuzz/corpus/<name>/` and `fuzz_targets/<name>.rs` spell it.
pub const TARGETS: [(&str, Target); 9] = [
    ("wire", wire),
    ("config", config),
    ("iotactilesim", iotactilesim),
    ("delimited", delimited),
    ("npy", npy),
    ("client_server", client_server),
    ("recording", recording),
    ("bundle", bundle),
    ("direction", direction),
];
