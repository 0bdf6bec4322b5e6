//! The configuration file as written: one serde struct per section, kebab
//! case, unknown keys rejected, and one `impl Default` per section holding
//! every default. A key without a safe default (the period, the service
//! names, the safety limits, the predictor) is an `Option` here, and the
//! resolver names it when it is missing.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;
use tactile_predictor::PredictorSpec;

use super::{RecorderPolicy, WaitStrategy};

#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawConfig {
    pub(super) gateway: RawGateway,
    pub(super) services: RawServices,
    pub(super) operator: RawDirection,
    pub(super) robot: RawDirection,
    pub(super) recording: RawRecording,
    pub(super) metrics: RawMetrics,
    pub(super) demo: RawDemo,
    /// Absent: both peers are on this host (no link).
    pub(super) link: Option<RawLink>,
    /// Absent: no live view.
    pub(super) live: Option<RawLive>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawLive {
    pub(super) listen: String,
    #[serde(default = "RawLive::default_rate_hz")]
    pub(super) rate_hz: f64,
    #[serde(default = "RawLive::default_queue_capacity")]
    pub(super) queue_capacity: usize,
    #[serde(default)]
    pub(super) allow_remote: bool,
}

impl RawLive {
    fn default_rate_hz() -> f64 {
        50.0
    }

    fn default_queue_capacity() -> usize {
        1024
    }
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawGateway {
    pub(super) node_name: String,
    pub(super) sample_period_us: Option<f64>,
    pub(super) deadline_slack_us: Option<f64>,
    pub(super) stream_timeout_ms: f64,
    pub(super) reorder_capacity: usize,
    pub(super) score_window: usize,
    pub(super) resync_gap: u64,
    pub(super) anchor_window: u64,
    pub(super) forward_late: bool,
    pub(super) predict_ahead: bool,
    pub(super) wait: WaitStrategy,
    pub(super) deadline_lead_us: f64,
    pub(super) forwarding_cpus: Vec<usize>,
    pub(super) worker_cpus: Vec<usize>,
    pub(super) realtime_priority: u32,
    pub(super) lock_memory: bool,
    pub(super) predictor_thread: bool,
}

impl Default for RawGateway {
    fn default() -> RawGateway {
        RawGateway {
            node_name: "tactile-gatewayd".into(),
            sample_period_us: None,
            deadline_slack_us: None,
            stream_timeout_ms: 500.0,
            reorder_capacity: 64,
            score_window: 4096,
            resync_gap: 1000,
            anchor_window: 1000,
            forward_late: false,
            predict_ahead: false,
            wait: WaitStrategy::Event,
            deadline_lead_us: 100.0,
            forwarding_cpus: Vec::new(),
            worker_cpus: Vec::new(),
            realtime_priority: 0,
            lock_memory: false,
            predictor_thread: false,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawServices {
    pub(super) operator_in: Option<String>,
    pub(super) operator_out: Option<String>,
    pub(super) robot_in: Option<String>,
    pub(super) robot_out: Option<String>,
    pub(super) stats: Option<String>,
    pub(super) subscriber_buffer: usize,
    pub(super) input_publishers: usize,
}

impl Default for RawServices {
    fn default() -> RawServices {
        RawServices {
            operator_in: None,
            operator_out: None,
            robot_in: None,
            robot_out: None,
            stats: None,
            subscriber_buffer: 1024,
            input_publishers: 1,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawDirection {
    pub(super) schema: String,
    /// The predictor crate's spec, as is.
    pub(super) predictor: Option<PredictorSpec>,
    pub(super) safety: RawSafety,
    pub(super) accuracy_range: BTreeMap<String, f64>,
}

impl Default for RawDirection {
    fn default() -> RawDirection {
        RawDirection {
            schema: "paper-default".into(),
            predictor: None,
            safety: RawSafety::default(),
            accuracy_range: BTreeMap::new(),
        }
    }
}

/// Every safety limit is required: none has a default that suits every robot.
/// The envelope is given per channel kind (`<kind>-limit`, `<kind>-step`),
/// with optional per-channel overrides under `envelope.<channel>`.
#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawSafety {
    pub(super) max_predictions: Option<u32>,
    pub(super) recover_samples: Option<u32>,
    pub(super) variance_limit: Option<f64>,
    pub(super) force_ramp_ms: Option<f64>,
    pub(super) release_ramp_ms: Option<f64>,
    pub(super) position_limit: Option<f64>,
    pub(super) velocity_limit: Option<f64>,
    pub(super) force_limit: Option<f64>,
    pub(super) position_step: Option<f64>,
    pub(super) velocity_step: Option<f64>,
    pub(super) force_step: Option<f64>,
    pub(super) envelope: BTreeMap<String, RawEnvelope>,
}

/// One channel's envelope override; what is left out keeps the kind's value.
#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawEnvelope {
    pub(super) min: Option<f64>,
    pub(super) max: Option<f64>,
    pub(super) max_step: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawRecording {
    pub(super) enabled: bool,
    pub(super) directory: PathBuf,
    pub(super) rotate_size_mb: f64,
    pub(super) rotate_interval_s: f64,
    pub(super) flush_interval_ms: f64,
    pub(super) queue_capacity: usize,
    pub(super) on_failure: RecorderPolicy,
    /// Octal digits, as a string: TOML has no octal literal a reader expects.
    pub(super) mode: String,
}

impl Default for RawRecording {
    fn default() -> RawRecording {
        RawRecording {
            enabled: false,
            directory: "recordings".into(),
            rotate_size_mb: 256.0,
            rotate_interval_s: 600.0,
            flush_interval_ms: 500.0,
            queue_capacity: 65536,
            on_failure: RecorderPolicy::KeepForwarding,
            mode: "600".into(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawMetrics {
    pub(super) stats_interval_ms: f64,
    pub(super) log_interval_s: f64,
    pub(super) prometheus_listen: Option<String>,
}

impl Default for RawMetrics {
    fn default() -> RawMetrics {
        RawMetrics {
            stats_interval_ms: 1000.0,
            log_interval_s: 5.0,
            prometheus_listen: None,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawDemo {
    pub(super) duration_s: f64,
    pub(super) trace: String,
    pub(super) seed: u64,
    pub(super) loss: f64,
    pub(super) burst_start: f64,
    pub(super) burst_length: f64,
    pub(super) jitter_us: f64,
    pub(super) delay_us: f64,
}

impl Default for RawDemo {
    fn default() -> RawDemo {
        RawDemo {
            duration_s: 20.0,
            trace: "sim".into(),
            seed: 0,
            loss: 0.1,
            burst_start: 0.002,
            burst_length: 20.0,
            jitter_us: 800.0,
            delay_us: 100.0,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawLink {
    pub(super) remote: Option<String>,
    pub(super) mode: String,
    pub(super) listen: Vec<String>,
    pub(super) connect: Vec<String>,
    pub(super) operator_key: String,
    pub(super) robot_key: String,
    pub(super) allow_insecure: bool,
    pub(super) low_latency: bool,
    pub(super) queue_capacity: usize,
    pub(super) tls: Option<RawTls>,
}

impl Default for RawLink {
    fn default() -> RawLink {
        RawLink {
            remote: None,
            mode: "peer".into(),
            listen: vec!["tcp/127.0.0.1:7447".into()],
            connect: Vec::new(),
            operator_key: "tactile/operator".into(),
            robot_key: "tactile/robot".into(),
            allow_insecure: false,
            low_latency: false,
            queue_capacity: 1024,
            tls: None,
        }
    }
}

/// Every path is required once `[link.tls]` is present: the link
/// authenticates both ends (mutual TLS).
#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub(super) struct RawTls {
    pub(super) root_ca: Option<PathBuf>,
    pub(super) certificate: Option<PathBuf>,
    pub(super) private_key: Option<PathBuf>,
}
