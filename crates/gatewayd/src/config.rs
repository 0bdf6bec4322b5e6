use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;

use crate::direction::DirectionParams;
use tactile_signal::{ChannelKind, Schema, Side};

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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawConfig {
    gateway: RawGateway,
    services: RawServices,
    operator: RawDirection,
    robot: RawDirection,
    #[serde(default)]
    recording: RawRecording,
    #[serde(default)]
    metrics: RawMetrics,
    #[serde(default)]
    demo: RawDemo,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawGateway {
    #[serde(default = "default_node_name")]
    node_name: String,
    sample_period_us: f64,
    deadline_slack_us: f64,
    #[serde(default = "default_stream_timeout_ms")]
    stream_timeout_ms: f64,
    #[serde(default = "default_reorder_capacity")]
    reorder_capacity: usize,
    #[serde(default = "default_score_window")]
    score_window: usize,
    #[serde(default = "default_resync_gap")]
    resync_gap: u64,
    #[serde(default = "default_anchor_window")]
    anchor_window: u64,
    #[serde(default)]
    forward_late: bool,
    #[serde(default)]
    predict_ahead: bool,
    #[serde(default)]
    wait: WaitStrategy,
    #[serde(default = "default_deadline_lead_us")]
    deadline_lead_us: f64,
}

fn default_deadline_lead_us() -> f64 {
    100.0
}

fn default_node_name() -> String {
    "tactile-gatewayd".into()
}
fn default_stream_timeout_ms() -> f64 {
    500.0
}
fn default_reorder_capacity() -> usize {
    64
}
fn default_score_window() -> usize {
    4096
}
fn default_resync_gap() -> u64 {
    1000
}
fn default_anchor_window() -> u64 {
    1000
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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawServices {
    operator_in: String,
    operator_out: String,
    robot_in: String,
    robot_out: String,
    stats: String,
    #[serde(default = "default_buffer")]
    subscriber_buffer: usize,
}

fn default_buffer() -> usize {
    1024
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawDirection {
    #[serde(default = "default_schema")]
    schema: String,
    predictor: RawPredictor,
    safety: RawSafety,
    #[serde(default)]
    accuracy_range: BTreeMap<String, f64>,
}

fn default_schema() -> String {
    "paper-default".into()
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawPredictor {
    bundle: Option<PathBuf>,
    #[serde(default)]
    require_bundle: bool,
    #[serde(default = "default_fallbacks")]
    fallbacks: Vec<String>,
    #[serde(default = "default_variance_bound")]
    variance_bound: f64,
    /// The online GP's settings when "gp" is a fallback (the predictor
    /// crate's `GpSpec`, kebab-case, unknown fields rejected).
    #[serde(default)]
    gp: tactile_predictor::GpSpec,
}

fn default_fallbacks() -> Vec<String> {
    vec!["gp".into(), "zoh".into()]
}
fn default_variance_bound() -> f64 {
    f64::INFINITY
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawSafety {
    max_predictions: u32,
    variance_limit: f64,
    force_ramp_ms: f64,
    force_limit: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawRecording {
    #[serde(default)]
    enabled: bool,
    #[serde(default = "default_recording_dir")]
    directory: PathBuf,
    #[serde(default = "default_rotate_size")]
    rotate_size_mb: f64,
    #[serde(default = "default_rotate_interval")]
    rotate_interval_s: f64,
    #[serde(default = "default_flush_ms")]
    flush_interval_ms: f64,
    #[serde(default = "default_queue")]
    queue_capacity: usize,
}

impl Default for RawRecording {
    fn default() -> RawRecording {
        RawRecording {
            enabled: false,
            directory: default_recording_dir(),
            rotate_size_mb: default_rotate_size(),
            rotate_interval_s: default_rotate_interval(),
            flush_interval_ms: default_flush_ms(),
            queue_capacity: default_queue(),
        }
    }
}

fn default_recording_dir() -> PathBuf {
    "recordings".into()
}
fn default_rotate_size() -> f64 {
    256.0
}
fn default_rotate_interval() -> f64 {
    600.0
}
fn default_flush_ms() -> f64 {
    500.0
}
fn default_queue() -> usize {
    65536
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawMetrics {
    #[serde(default = "default_stats_ms")]
    stats_interval_ms: f64,
    #[serde(default = "default_log_s")]
    log_interval_s: f64,
    prometheus_listen: Option<String>,
}

impl Default for RawMetrics {
    fn default() -> RawMetrics {
        RawMetrics {
            stats_interval_ms: default_stats_ms(),
            log_interval_s: default_log_s(),
            prometheus_listen: None,
        }
    }
}

fn default_stats_ms() -> f64 {
    1000.0
}
fn default_log_s() -> f64 {
    5.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawDemo {
    #[serde(default = "default_demo_duration")]
    duration_s: f64,
    #[serde(default = "default_demo_trace")]
    trace: String,
    #[serde(default)]
    seed: u64,
    #[serde(default = "default_demo_loss")]
    loss: f64,
    #[serde(default = "default_demo_burst_start")]
    burst_start: f64,
    #[serde(default = "default_demo_burst_length")]
    burst_length: f64,
    #[serde(default = "default_demo_jitter")]
    jitter_us: f64,
    #[serde(default = "default_demo_delay")]
    delay_us: f64,
}

impl Default for RawDemo {
    fn default() -> RawDemo {
        RawDemo {
            duration_s: default_demo_duration(),
            trace: default_demo_trace(),
            seed: 0,
            loss: default_demo_loss(),
            burst_start: default_demo_burst_start(),
            burst_length: default_demo_burst_length(),
            jitter_us: default_demo_jitter(),
            delay_us: default_demo_delay(),
        }
    }
}

fn default_demo_duration() -> f64 {
    20.0
}
fn default_demo_trace() -> String {
    "sim".into()
}
fn default_demo_loss() -> f64 {
    0.1
}
fn default_demo_burst_start() -> f64 {
    0.002
}
fn default_demo_burst_length() -> f64 {
    20.0
}
fn default_demo_jitter() -> f64 {
    800.0
}
fn default_demo_delay() -> f64 {
    100.0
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

/// One member of a predictor fallback chain.
#[derive(Debug, Clone, PartialEq)]
pub enum PredictorChoice {
    /// An ONNX network from a model bundle directory.
    Bundle(PathBuf),
    /// The online Gaussian process with these settings.
    Gp(tactile_predictor::GpSpec),
    /// Linear extrapolation.
    Linear,
    /// Zero-order hold.
    Zoh,
}

/// A direction's predictor: the chain tried in order, and the bound on the
/// predicted variance above which a member falls through to the next.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictorPlan {
    /// Members, first preferred.
    pub chain: Vec<PredictorChoice>,
    /// The fallback chain's uncertainty gate.
    pub variance_bound: f64,
    /// The configured bundle was absent and not required.
    pub missing_bundle: Option<PathBuf>,
}

/// A direction's resolved configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionConfig {
    /// Deadlines, safety and scoring.
    pub params: DirectionParams,
    /// What predicts.
    pub predictor: PredictorPlan,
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
    pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
        let raw: RawConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        Resolver {
            path,
            base: path.parent().unwrap_or(Path::new(".")),
        }
        .resolve(raw)
    }

    /// The direction carrying `side`'s samples.
    pub fn direction(&self, side: Side) -> &DirectionConfig {
        match side {
            Side::Operator => &self.operator,
            Side::Robot => &self.robot,
        }
    }
}

struct Resolver<'a> {
    path: &'a Path,
    base: &'a Path,
}

impl Resolver<'_> {
    fn invalid(&self, field: &str, message: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            path: self.path.to_owned(),
            field: field.to_owned(),
            message: message.into(),
        }
    }

    fn positive(&self, field: &str, value: f64) -> Result<f64, ConfigError> {
        if value.is_finite() && value > 0.0 {
            Ok(value)
        } else {
            Err(self.invalid(
                field,
                format!("must be a positive finite number, got {value}"),
            ))
        }
    }

    fn non_negative(&self, field: &str, value: f64) -> Result<f64, ConfigError> {
        if value.is_finite() && value >= 0.0 {
            Ok(value)
        } else {
            Err(self.invalid(field, format!("must be a finite number >= 0, got {value}")))
        }
    }

    fn probability(&self, field: &str, value: f64) -> Result<f64, ConfigError> {
        if (0.0..=1.0).contains(&value) {
            Ok(value)
        } else {
            Err(self.invalid(field, format!("must lie in [0, 1], got {value}")))
        }
    }

    fn service(&self, field: &str, name: &str) -> Result<String, ConfigError> {
        iceoryx2::prelude::ServiceName::new(name).map_err(|e| {
            self.invalid(
                field,
                format!("`{name}` is not a valid iceoryx2 service name ({e:?})"),
            )
        })?;
        Ok(name.to_owned())
    }

    fn resolve(&self, raw: RawConfig) -> Result<Config, ConfigError> {
        let g = &raw.gateway;
        iceoryx2::prelude::NodeName::new(&g.node_name).map_err(|e| {
            self.invalid(
                "gateway.node-name",
                format!("not a valid iceoryx2 node name ({e:?})"),
            )
        })?;
        let period_us = self.positive("gateway.sample-period-us", g.sample_period_us)?;
        let slack_us = self.non_negative("gateway.deadline-slack-us", g.deadline_slack_us)?;
        let timeout_ms = self.positive("gateway.stream-timeout-ms", g.stream_timeout_ms)?;
        let lead_us = self.non_negative("gateway.deadline-lead-us", g.deadline_lead_us)?;
        if lead_us > period_us {
            return Err(self.invalid(
                "gateway.deadline-lead-us",
                "must not exceed gateway.sample-period-us",
            ));
        }
        if timeout_ms * 1000.0 <= slack_us + period_us {
            return Err(self.invalid(
                "gateway.stream-timeout-ms",
                "must exceed one sample period plus the deadline slack",
            ));
        }
        if !(1..=4096).contains(&g.reorder_capacity) {
            return Err(self.invalid("gateway.reorder-capacity", "must lie in 1..=4096"));
        }
        if !(16..=1 << 20).contains(&g.score_window) {
            return Err(self.invalid("gateway.score-window", "must lie in 16..=1048576"));
        }
        if g.resync_gap < g.reorder_capacity as u64 {
            return Err(self.invalid(
                "gateway.resync-gap",
                "must be at least gateway.reorder-capacity",
            ));
        }
        if g.anchor_window == 0 {
            return Err(self.invalid("gateway.anchor-window", "must be at least 1"));
        }

        let s = &raw.services;
        let services = Services {
            operator_in: self.service("services.operator-in", &s.operator_in)?,
            operator_out: self.service("services.operator-out", &s.operator_out)?,
            robot_in: self.service("services.robot-in", &s.robot_in)?,
            robot_out: self.service("services.robot-out", &s.robot_out)?,
            stats: self.service("services.stats", &s.stats)?,
            subscriber_buffer: s.subscriber_buffer,
        };
        let names = [
            ("services.operator-in", &services.operator_in),
            ("services.operator-out", &services.operator_out),
            ("services.robot-in", &services.robot_in),
            ("services.robot-out", &services.robot_out),
            ("services.stats", &services.stats),
        ];
        for (i, (field, name)) in names.iter().enumerate() {
            if names[..i].iter().any(|(_, other)| other == name) {
                return Err(self.invalid(field, format!("`{name}` is used twice")));
            }
        }
        if !(16..=65536).contains(&services.subscriber_buffer) {
            return Err(self.invalid("services.subscriber-buffer", "must lie in 16..=65536"));
        }

        let timing = Timing {
            period_ns: (period_us * 1e3).round() as u64,
            slack_ns: (slack_us * 1e3).round() as u64,
            stream_timeout_ns: (timeout_ms * 1e6).round() as u64,
            reorder_capacity: g.reorder_capacity,
            score_window: g.score_window,
            forward_late: g.forward_late,
            predict_ahead: g.predict_ahead,
            resync_gap: g.resync_gap,
            anchor_window: g.anchor_window,
        };
        let operator = self.direction("operator", Side::Operator, &raw.operator, &timing)?;
        let robot = self.direction("robot", Side::Robot, &raw.robot, &timing)?;

        let r = &raw.recording;
        let recording = if r.enabled {
            Some(RecordingConfig {
                directory: self.base.join(&r.directory),
                rotate_size_bytes: (self.positive("recording.rotate-size-mb", r.rotate_size_mb)?
                    * 1e6) as u64,
                rotate_interval: Duration::from_secs_f64(
                    self.positive("recording.rotate-interval-s", r.rotate_interval_s)?,
                ),
                flush_interval: {
                    let ms = self.positive("recording.flush-interval-ms", r.flush_interval_ms)?;
                    if ms > 1000.0 {
                        return Err(self.invalid(
                            "recording.flush-interval-ms",
                            "must be at most 1000 so a crash loses at most one second",
                        ));
                    }
                    Duration::from_secs_f64(ms / 1e3)
                },
                queue_capacity: if (1024..=1 << 22).contains(&r.queue_capacity) {
                    r.queue_capacity
                } else {
                    return Err(
                        self.invalid("recording.queue-capacity", "must lie in 1024..=4194304")
                    );
                },
            })
        } else {
            None
        };

        let m = &raw.metrics;
        let prometheus = match &m.prometheus_listen {
            None => None,
            Some(addr) => {
                let parsed: SocketAddr = addr.parse().map_err(|e| {
                    self.invalid(
                        "metrics.prometheus-listen",
                        format!("`{addr}` is not an address:port ({e})"),
                    )
                })?;
                if !parsed.ip().is_loopback() {
                    return Err(self.invalid(
                        "metrics.prometheus-listen",
                        format!(
                            "`{addr}` is not a loopback address; the endpoint is unauthenticated"
                        ),
                    ));
                }
                Some(parsed)
            }
        };
        let metrics = MetricsConfig {
            stats_interval: Duration::from_secs_f64(
                self.positive("metrics.stats-interval-ms", m.stats_interval_ms)? / 1e3,
            ),
            log_interval: Duration::from_secs_f64(
                self.positive("metrics.log-interval-s", m.log_interval_s)?,
            ),
            prometheus,
        };

        let d = &raw.demo;
        let demo = DemoConfig {
            duration: Duration::from_secs_f64(self.positive("demo.duration-s", d.duration_s)?),
            trace: {
                let parsed = crate::peer::TraceSource::parse(
                    &d.trace,
                    tactile_sim::Task::TappingMaxStiffnessZ,
                    d.seed,
                )
                .map_err(|e| self.invalid("demo.trace", e))?;
                match parsed {
                    crate::peer::TraceSource::File(path) => {
                        let path = self.base.join(path);
                        if !path.exists() {
                            return Err(self.invalid(
                                "demo.trace",
                                format!("{} does not exist (use `sim` or `sim:<task>` for the simulator)", path.display()),
                            ));
                        }
                        path.display().to_string()
                    }
                    crate::peer::TraceSource::Simulated { .. } => d.trace.clone(),
                }
            },
            seed: d.seed,
            loss: self.probability("demo.loss", d.loss)?,
            burst_start: self.probability("demo.burst-start", d.burst_start)?,
            burst_length: {
                let v = self.positive("demo.burst-length", d.burst_length)?;
                if v < 1.0 {
                    return Err(self.invalid("demo.burst-length", "must be at least 1 sample"));
                }
                v
            },
            jitter_us: self.non_negative("demo.jitter-us", d.jitter_us)?,
            delay_us: self.non_negative("demo.delay-us", d.delay_us)?,
        };

        Ok(Config {
            source: self.path.to_owned(),
            node_name: g.node_name.clone(),
            wait: g.wait,
            deadline_lead_ns: (lead_us * 1e3).round() as u64,
            services,
            operator,
            robot,
            recording,
            metrics,
            demo,
        })
    }

    fn direction(
        &self,
        key: &str,
        side: Side,
        raw: &RawDirection,
        timing: &Timing,
    ) -> Result<DirectionConfig, ConfigError> {
        let field = |name: &str| format!("{key}.{name}");
        let schema = match raw.schema.as_str() {
            "paper-default" => Schema::paper_default(side),
            "one-dof" => Schema::one_dof(side),
            "six-dof" => Schema::six_dof(side),
            file => {
                let path = self.base.join(file);
                let schema = Schema::from_toml_path(&path).map_err(|e| {
                    self.invalid(
                        &field("schema"),
                        format!("`{file}` is neither paper-default, one-dof, six-dof nor a readable schema file: {e}"),
                    )
                })?;
                if schema.side != side {
                    return Err(self.invalid(
                        &field("schema"),
                        format!(
                            "{} describes the {} side",
                            path.display(),
                            schema.side.name()
                        ),
                    ));
                }
                schema
            }
        };
        if schema.len() > tactile_signal::MAX_CHANNELS {
            return Err(self.invalid(
                &field("schema"),
                format!(
                    "{} channels exceed the wire's {}",
                    schema.len(),
                    tactile_signal::MAX_CHANNELS
                ),
            ));
        }
        let safety = &raw.safety;
        if safety.max_predictions == 0 {
            return Err(self.invalid(&field("safety.max-predictions"), "must be at least 1"));
        }
        let variance_limit =
            self.positive(&field("safety.variance-limit"), safety.variance_limit)?;
        let ramp_ms = self.positive(&field("safety.force-ramp-ms"), safety.force_ramp_ms)?;
        let force_limit = self.positive(&field("safety.force-limit"), safety.force_limit)?;
        let output_limit = schema
            .channels
            .iter()
            .map(|c| match c.kind {
                ChannelKind::Force => c.limit.min(force_limit),
                _ => c.limit,
            })
            .collect();

        let mut accuracy_range: Vec<f64> = schema.channels.iter().map(|c| 2.0 * c.limit).collect();
        for (name, value) in &raw.accuracy_range {
            let f = field(&format!("accuracy-range.{name}"));
            let Some(i) = schema.index_of(name) else {
                return Err(self.invalid(&f, format!("no channel `{name}` in the {key} schema")));
            };
            accuracy_range[i] = self.positive(&f, *value)?;
        }

        let p = &raw.predictor;
        let mut chain = Vec::new();
        let mut missing_bundle = None;
        if let Some(bundle) = &p.bundle {
            let dir = self.base.join(bundle);
            if dir.join("bundle.json").is_file() {
                chain.push(PredictorChoice::Bundle(dir));
            } else if p.require_bundle {
                return Err(self.invalid(
                    &field("predictor.bundle"),
                    format!(
                        "{} has no bundle.json and predictor.require-bundle is set",
                        dir.display()
                    ),
                ));
            } else {
                missing_bundle = Some(dir);
            }
        }
        for (i, name) in p.fallbacks.iter().enumerate() {
            chain.push(match name.as_str() {
                "gp" => {
                    // Channel names and sizes are checked here, not at start.
                    if let Err(e) = p.gp.to_config(&schema) {
                        return Err(self.invalid(&field("predictor.gp"), e.to_string()));
                    }
                    PredictorChoice::Gp(p.gp.clone())
                }
                "linear" => PredictorChoice::Linear,
                "zoh" => PredictorChoice::Zoh,
                other => {
                    return Err(self.invalid(
                        &field(&format!("predictor.fallbacks[{i}]")),
                        format!("unknown predictor `{other}` (expected gp, linear or zoh)"),
                    ));
                }
            });
        }
        if chain.is_empty() {
            return Err(self.invalid(
                &field("predictor"),
                "needs a bundle or at least one fallback",
            ));
        }
        if p.variance_bound.is_nan() || p.variance_bound <= 0.0 {
            return Err(self.invalid(
                &field("predictor.variance-bound"),
                "must be positive (or inf)",
            ));
        }

        Ok(DirectionConfig {
            params: DirectionParams {
                schema,
                period_ns: timing.period_ns,
                slack_ns: timing.slack_ns,
                stream_timeout_ns: timing.stream_timeout_ns,
                reorder_capacity: timing.reorder_capacity,
                score_window: timing.score_window,
                forward_late: timing.forward_late,
                predict_ahead: timing.predict_ahead,
                resync_gap: timing.resync_gap,
                anchor_window: timing.anchor_window,
                max_predictions: safety.max_predictions,
                variance_limit,
                force_ramp_ns: (ramp_ms * 1e6).round() as u64,
                output_limit,
                accuracy_range,
            },
            predictor: PredictorPlan {
                chain,
                variance_bound: p.variance_bound,
                missing_bundle,
            },
        })
    }
}

struct Timing {
    period_ns: u64,
    slack_ns: u64,
    stream_timeout_ns: u64,
    reorder_capacity: usize,
    score_window: usize,
    forward_late: bool,
    predict_ahead: bool,
    resync_gap: u64,
    anchor_window: u64,
}
