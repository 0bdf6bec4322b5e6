//! The gateway's configuration: the TOML file ([`raw`]) validated into the
//! types below ([`resolve`], [`direction`], [`demo`]) before anything starts,
//! so that nothing in a [`Config`] can fail at run time except a bundle's
//! content, which [`crate::build`] checks.

mod demo;
mod direction;
mod link;
#[cfg(test)]
mod link_tests;
mod live;
mod raw;
mod resolve;
mod summary;
#[cfg(test)]
mod tests;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;
use tactile_predictor::PredictorSpec;
use tactile_signal::Side;

use crate::direction::DirectionParams;
use crate::realtime::RealtimeConfig;

pub use link::{LinkConfig, LinkMode, TlsConfig};
pub use live::LiveConfig;

/// What went wrong loading a configuration. Every variant names the file and,
/// where it applies, the dotted field path (`robot.safety.force-limit`).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid TOML or has unknown or mistyped fields.
    #[error("config {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, naming the key and line.
        message: String,
    },
    /// A field has a value outside what the gateway can run with.
    #[error("config {path}: field `{field}`: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Dotted field path.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// How the gateway waits for samples and deadlines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// Busy-poll the subscribers on one core: lowest latency, one core at 100 %.
    Spin,
    /// Sleep in an iceoryx2 WaitSet on the peers' event notifications,
    /// bounded by the next deadline.
    #[default]
    Event,
}

/// What the gateway does when the recorder fails (a full disk, an I/O error).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RecorderPolicy {
    /// Log it, export it, and keep forwarding without a recording.
    #[default]
    KeepForwarding,
    /// Log it and exit non-zero: no stream without its recording.
    Exit,
}

/// The iceoryx2 service names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Services {
    /// Operator samples into the gateway.
    pub operator_in: String,
    /// Operator samples out to the robot.
    pub operator_out: String,
    /// Robot samples into the gateway.
    pub robot_in: String,
    /// Robot samples out to the operator.
    pub robot_out: String,
    /// Gateway statistics.
    pub stats: String,
    /// Queue depth of every subscriber.
    pub subscriber_buffer: usize,
    /// Publishers each input service admits (an output admits one: the gateway).
    pub input_publishers: usize,
}

impl Services {
    /// The service a side publishes into the gateway.
    pub fn input(&self, side: Side) -> &str {
        match side {
            Side::Operator => &self.operator_in,
            Side::Robot => &self.robot_in,
        }
    }
    /// The service on which the gateway publishes a side's stream.
    pub fn output(&self, side: Side) -> &str {
        match side {
            Side::Operator => &self.operator_out,
            Side::Robot => &self.robot_out,
        }
    }
}

/// A direction's resolved configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionConfig {
    /// Deadlines, safety and scoring.
    pub params: DirectionParams,
    /// What predicts, as the predictor crate describes it, bundle paths
    /// resolved against the config file's directory.
    pub predictor: PredictorSpec,
}

/// Recording settings.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingConfig {
    /// Directory of the MCAP files.
    pub directory: PathBuf,
    /// Start a new file after this many bytes.
    pub rotate_size_bytes: u64,
    /// Start a new file after this long.
    pub rotate_interval: Duration,
    /// Flush at least this often.
    pub flush_interval: Duration,
    /// Records buffered between the loop and the writer thread.
    pub queue_capacity: usize,
    /// What a recorder failure does to the gateway.
    pub on_failure: RecorderPolicy,
    /// Unix permission bits of each recording file.
    pub mode: u32,
}

/// Metrics settings.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsConfig {
    /// Period of the stats service message and the recorded `/stats`.
    pub stats_interval: Duration,
    /// Period of the one-line log summary.
    pub log_interval: Duration,
    /// Loopback address of the Prometheus endpoint, if enabled.
    pub prometheus: Option<SocketAddr>,
}

/// What the demo's peers simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoConfig {
    /// How long the demo runs.
    pub duration: Duration,
    /// `sim`, `sim:<task>` or a trace file (resolved against the config's directory).
    pub trace: String,
    /// Seed of the simulator and the impairments.
    pub seed: u64,
    /// Bernoulli loss probability.
    pub loss: f64,
    /// Per-sample probability that a loss burst starts.
    pub burst_start: f64,
    /// Mean burst length in samples.
    pub burst_length: f64,
    /// Standard deviation of the normal jitter, µs.
    pub jitter_us: f64,
    /// Constant delay, µs.
    pub delay_us: f64,
}

/// A validated gateway configuration: nothing in it can fail at run time.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// The file it came from.
    pub source: PathBuf,
    /// iceoryx2 node name.
    pub node_name: String,
    /// Wait strategy of the main loop.
    pub wait: WaitStrategy,
    /// Event mode: how long before a deadline the loop wakes and spins to
    /// it, so that a miss is acted on at the deadline rather than one event
    /// wake-up (tens of µs) after it. 0 wakes at the deadline itself.
    pub deadline_lead_ns: u64,
    /// CPUs, scheduling priority and locked memory of the gateway's threads.
    pub realtime: RealtimeConfig,
    /// Service names.
    pub services: Services,
    /// Operator → robot.
    pub operator: DirectionConfig,
    /// Robot → operator.
    pub robot: DirectionConfig,
    /// Recording, if enabled.
    pub recording: Option<RecordingConfig>,
    /// Metrics.
    pub metrics: MetricsConfig,
    /// Demo settings.
    pub demo: DemoConfig,
    /// The link to the other site; `None`: both peers are on this host.
    pub link: Option<LinkConfig>,
    /// The live view; `None`: off.
    pub live: Option<LiveConfig>,
}

impl Config {
    /// Reads and validates a config file. Relative paths inside it resolve
    /// against the file's directory.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_owned(),
            source,
        })?;
        Config::parse(&text, path)
    }

    /// Validates config text; `path` names it in errors and anchors relative paths.
    ///
    /// A file may start from another: `extends = "edge.toml"` (relative to
    /// the file) reads that one first, and every key given here replaces
    /// the base's, table by table (an array, such as a chain's members,
    /// is replaced whole). Relative paths still resolve against the
    /// directory of `path`, the file named on the command line.
    pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
        let parse_error = |path: &Path, e: &dyn std::fmt::Display| ConfigError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        };
        // Only a file that extends another goes through a `toml::Table`:
        // its integers are i64, and a u64 field's overflow must still be
        // the resolver's named refusal.
        #[derive(Deserialize)]
        struct Extends {
            extends: Option<toml::Value>,
        }
        let probe: Extends = toml::from_str(text).map_err(|e| parse_error(path, &e))?;
        let raw: raw::RawConfig = if probe.extends.is_some() {
            let table: toml::Table = toml::from_str(text).map_err(|e| parse_error(path, &e))?;
            let merged = extends(table, path, 0)?;
            serde::Deserialize::deserialize(toml::Value::Table(merged))
                .map_err(|e: toml::de::Error| parse_error(path, &e))?
        } else {
            toml::from_str(text).map_err(|e| parse_error(path, &e))?
        };
        resolve::Resolver::new(path).resolve(raw)
    }

    /// The direction carrying `side`'s samples.
    pub fn direction(&self, side: Side) -> &DirectionConfig {
        match side {
            Side::Operator => &self.operator,
            Side::Robot => &self.robot,
        }
    }

    /// Whether `side`'s samples arrive over the link (predicted here).
    pub fn arrives_over_link(&self, side: Side) -> bool {
        self.link.as_ref().is_some_and(|l| l.remote == side)
    }

    /// Whether `side`'s samples leave over the link unpredicted (the other
    /// site predicts them).
    pub fn relayed_over_link(&self, side: Side) -> bool {
        self.link
            .as_ref()
            .is_some_and(|l| l.remote == side.opposite())
    }

    /// Both directions with their config keys, operator first.
    pub fn directions(&self) -> [(&'static str, &DirectionConfig); 2] {
        [("operator", &self.operator), ("robot", &self.robot)]
    }
}

/// The key naming a base configuration.
const EXTENDS: &str = "extends";
/// Bases of bases followed at most: enough for any layering, and a cycle
/// ends in an error rather than a stack overflow.
const MAX_EXTENDS_DEPTH: usize = 4;

/// `table` on top of the file its `extends` names (recursively).
fn extends(mut table: toml::Table, path: &Path, depth: usize) -> Result<toml::Table, ConfigError> {
    let Some(base) = table.remove(EXTENDS) else {
        return Ok(table);
    };
    let invalid = |message: String| ConfigError::Invalid {
        path: path.to_owned(),
        field: EXTENDS.into(),
        message,
    };
    let toml::Value::String(base) = base else {
        return Err(invalid("must be a path to another config file".into()));
    };
    if depth >= MAX_EXTENDS_DEPTH {
        return Err(invalid(format!(
            "more than {MAX_EXTENDS_DEPTH} levels of extends (a cycle?)"
        )));
    }
    let base_path = path.parent().unwrap_or(Path::new(".")).join(base);
    let text = std::fs::read_to_string(&base_path).map_err(|source| ConfigError::Read {
        path: base_path.clone(),
        source,
    })?;
    let base_table: toml::Table = toml::from_str(&text).map_err(|e| ConfigError::Parse {
        path: base_path.clone(),
        message: e.to_string(),
    })?;
    let mut merged = extends(base_table, &base_path, depth + 1)?;
    merge(&mut merged, table);
    Ok(merged)
}

/// Replaces `base`'s keys by `over`'s, descending into tables present in both.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}
