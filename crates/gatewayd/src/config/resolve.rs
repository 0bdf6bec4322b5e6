//! Validation of the raw file into a [`Config`]: the `[gateway]`,
//! `[services]`, `[recording]` and `[metrics]` sections here, the directions
//! and the demo in their own modules. Every error names the dotted key.

use std::net::SocketAddr;
use std::path::Path;
use std::time::Duration;

use super::raw::{RawConfig, RawGateway, RawMetrics, RawRecording, RawServices};
use super::{Config, ConfigError, MetricsConfig, RecordingConfig, Services};
use crate::direction::StreamParams;
use crate::realtime::{self, RealtimeConfig};
use tactile_signal::Side;

/// The longest duration any field may name: one day.
const MAX_DURATION_NS: f64 = 86_400e9;

/// The largest `gateway.resync-gap`.
const MAX_RESYNC_GAP: u64 = 100_000;

/// The file being resolved: named in errors, and the base of relative paths.
pub(super) struct Resolver<'a> {
    pub(super) path: &'a Path,
    pub(super) base: &'a Path,
}

impl<'a> Resolver<'a> {
    pub(super) fn new(path: &'a Path) -> Resolver<'a> {
        Resolver {
            path,
            base: path.parent().unwrap_or(Path::new(".")),
        }
    }

    pub(super) fn invalid(&self, field: &str, message: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            path: self.path.to_owned(),
            field: field.to_owned(),
            message: message.into(),
        }
    }

    pub(super) fn required<T: Clone>(
        &self,
        field: &str,
        value: &Option<T>,
    ) -> Result<T, ConfigError> {
        value
            .clone()
            .ok_or_else(|| self.invalid(field, "is required"))
    }

    pub(super) fn positive(&self, field: &str, value: f64) -> Result<f64, ConfigError> {
        if value.is_finite() && value > 0.0 {
            Ok(value)
        } else {
            Err(self.invalid(
                field,
                format!("must be a positive finite number, got {value}"),
            ))
        }
    }

    pub(super) fn non_negative(&self, field: &str, value: f64) -> Result<f64, ConfigError> {
        if value.is_finite() && value >= 0.0 {
            Ok(value)
        } else {
            Err(self.invalid(field, format!("must be a finite number >= 0, got {value}")))
        }
    }

    /// `value` units of `unit_ns` nanoseconds as whole nanoseconds: at
    /// least 1 ns (a period that rounds to zero would spin forever) and at
    /// most a day (beyond it sums with a clock reading could overflow).
    pub(super) fn duration_ns(
        &self,
        field: &str,
        value: f64,
        unit_ns: f64,
    ) -> Result<u64, ConfigError> {
        let ns = (value * unit_ns).round();
        if ns.is_finite() && (1.0..=MAX_DURATION_NS).contains(&ns) {
            Ok(ns as u64)
        } else {
            Err(self.invalid(
                field,
                format!(
                    "must be between 1 ns and one day, got {value} ({} ns)",
                    value * unit_ns
                ),
            ))
        }
    }

    /// As [`Resolver::duration_ns`], as a [`Duration`].
    pub(super) fn duration(
        &self,
        field: &str,
        value: f64,
        unit_ns: f64,
    ) -> Result<Duration, ConfigError> {
        self.duration_ns(field, value, unit_ns)
            .map(Duration::from_nanos)
    }

    pub(super) fn probability(&self, field: &str, value: f64) -> Result<f64, ConfigError> {
        if (0.0..=1.0).contains(&value) {
            Ok(value)
        } else {
            Err(self.invalid(field, format!("must lie in [0, 1], got {value}")))
        }
    }

    fn service(&self, field: &str, name: &Option<String>) -> Result<String, ConfigError> {
        let name = self.required(field, name)?;
        iceoryx2::prelude::ServiceName::new(&name).map_err(|e| {
            self.invalid(
                field,
                format!("`{name}` is not a valid iceoryx2 service name ({e:?})"),
            )
        })?;
        Ok(name)
    }

    pub(super) fn resolve(&self, raw: RawConfig) -> Result<Config, ConfigError> {
        let g = &raw.gateway;
        iceoryx2::prelude::NodeName::new(&g.node_name).map_err(|e| {
            self.invalid(
                "gateway.node-name",
                format!("not a valid iceoryx2 node name ({e:?})"),
            )
        })?;
        let (stream, lead_ns) = self.gateway(g)?;
        let services = self.services(&raw.services)?;
        let operator = self.direction("operator", Side::Operator, &raw.operator, &stream)?;
        let robot = self.direction("robot", Side::Robot, &raw.robot, &stream)?;
        Ok(Config {
            source: self.path.to_owned(),
            node_name: g.node_name.clone(),
            wait: g.wait,
            deadline_lead_ns: lead_ns,
            realtime: self.realtime(g)?,
            services,
            operator,
            robot,
            recording: self.recording(&raw.recording)?,
            metrics: self.metrics(&raw.metrics)?,
            demo: self.demo(&raw.demo)?,
            link: self.link(&raw.link)?,
            live: self.live(&raw.live)?,
        })
    }

    /// `[gateway]`'s CPU, priority and memory settings.
    fn realtime(&self, g: &RawGateway) -> Result<RealtimeConfig, ConfigError> {
        let configured = realtime::configured_cpus();
        let cpus = |field: &str, list: &[usize]| -> Result<Vec<usize>, ConfigError> {
            if let Some(&cpu) = list
                .iter()
                .find(|&&c| c >= configured.min(libc::CPU_SETSIZE as usize))
            {
                return Err(self.invalid(
                    field,
                    format!(
                        "CPU {cpu} does not exist (this machine has CPUs 0..{})",
                        configured - 1
                    ),
                ));
            }
            let mut sorted = list.to_vec();
            sorted.sort_unstable();
            sorted.dedup();
            Ok(sorted)
        };
        let fifo_priority = match g.realtime_priority {
            0 => None,
            p @ 1..=99 => Some(p as u8),
            p => {
                return Err(self.invalid(
                    "gateway.realtime-priority",
                    format!("SCHED_FIFO priorities are 1..=99 (0: off), got {p}"),
                ));
            }
        };
        Ok(RealtimeConfig {
            forwarding_cpus: cpus("gateway.forwarding-cpus", &g.forwarding_cpus)?,
            worker_cpus: cpus("gateway.worker-cpus", &g.worker_cpus)?,
            fifo_priority,
            lock_memory: g.lock_memory,
            predictor_thread: g.predictor_thread,
        })
    }

    /// The per-stream settings of `[gateway]`, and the deadline lead in ns.
    fn gateway(&self, g: &RawGateway) -> Result<(StreamParams, u64), ConfigError> {
        let period_us = self.positive(
            "gateway.sample-period-us",
            self.required("gateway.sample-period-us", &g.sample_period_us)?,
        )?;
        let slack_us = self.non_negative(
            "gateway.deadline-slack-us",
            self.required("gateway.deadline-slack-us", &g.deadline_slack_us)?,
        )?;
        let timeout_ms = self.positive("gateway.stream-timeout-ms", g.stream_timeout_ms)?;
        let lead_us = self.non_negative("gateway.deadline-lead-us", g.deadline_lead_us)?;
        let period_ns = self.duration_ns("gateway.sample-period-us", period_us, 1e3)?;
        // A zero slack is allowed; anything else goes through the same bound.
        let slack_ns = if slack_us == 0.0 {
            0
        } else {
            self.duration_ns("gateway.deadline-slack-us", slack_us, 1e3)?
        };
        let lead_ns = if lead_us == 0.0 {
            0
        } else {
            self.duration_ns("gateway.deadline-lead-us", lead_us, 1e3)?
        };
        let stream_timeout_ns = self.duration_ns("gateway.stream-timeout-ms", timeout_ms, 1e6)?;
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
        // A forward jump within the gap is substituted at once, one
        // prediction per skipped sequence number: the gap bounds that work.
        if g.resync_gap > MAX_RESYNC_GAP {
            return Err(self.invalid(
                "gateway.resync-gap",
                format!("must be at most {MAX_RESYNC_GAP}, got {}", g.resync_gap),
            ));
        }
        if !(1..=1 << 20).contains(&g.anchor_window) {
            return Err(self.invalid("gateway.anchor-window", "must lie in 1..=1048576"));
        }
        let stream = StreamParams {
            period_ns,
            slack_ns,
            stream_timeout_ns,
            reorder_capacity: g.reorder_capacity,
            score_window: g.score_window,
            forward_late: g.forward_late,
            predict_ahead: g.predict_ahead,
            resync_gap: g.resync_gap,
            anchor_window: g.anchor_window,
        };
        Ok((stream, lead_ns))
    }

    fn services(&self, s: &RawServices) -> Result<Services, ConfigError> {
        let services = Services {
            operator_in: self.service("services.operator-in", &s.operator_in)?,
            operator_out: self.service("services.operator-out", &s.operator_out)?,
            robot_in: self.service("services.robot-in", &s.robot_in)?,
            robot_out: self.service("services.robot-out", &s.robot_out)?,
            stats: self.service("services.stats", &s.stats)?,
            subscriber_buffer: s.subscriber_buffer,
            input_publishers: s.input_publishers,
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
        if !(1..=8).contains(&services.input_publishers) {
            return Err(self.invalid("services.input-publishers", "must lie in 1..=8"));
        }
        if !(16..=65536).contains(&services.subscriber_buffer) {
            return Err(self.invalid("services.subscriber-buffer", "must lie in 16..=65536"));
        }
        Ok(services)
    }

    fn recording(&self, r: &RawRecording) -> Result<Option<RecordingConfig>, ConfigError> {
        if !r.enabled {
            return Ok(None);
        }
        let rotate_size_mb = self.positive("recording.rotate-size-mb", r.rotate_size_mb)?;
        if !(0.001..=1e6).contains(&rotate_size_mb) {
            return Err(self.invalid(
                "recording.rotate-size-mb",
                format!("must lie in 0.001..=1000000, got {rotate_size_mb}"),
            ));
        }
        let rotate_interval = self.duration(
            "recording.rotate-interval-s",
            self.positive("recording.rotate-interval-s", r.rotate_interval_s)?,
            1e9,
        )?;
        let flush_ms = self.positive("recording.flush-interval-ms", r.flush_interval_ms)?;
        if flush_ms > 1000.0 {
            return Err(self.invalid(
                "recording.flush-interval-ms",
                "must be at most 1000 so a crash loses at most one second",
            ));
        }
        let mode = u32::from_str_radix(&r.mode, 8)
            .ok()
            .filter(|m| *m <= 0o777 && m & 0o600 == 0o600 && m & 0o002 == 0)
            .ok_or_else(|| {
                self.invalid(
                    "recording.mode",
                    format!(
                        "`{}` is not octal permission bits with owner read-write and no world write (e.g. \"600\")",
                        r.mode
                    ),
                )
            })?;
        if !(1024..=1 << 22).contains(&r.queue_capacity) {
            return Err(self.invalid("recording.queue-capacity", "must lie in 1024..=4194304"));
        }
        Ok(Some(RecordingConfig {
            directory: self.base.join(&r.directory),
            rotate_size_bytes: (rotate_size_mb * 1e6) as u64,
            rotate_interval,
            flush_interval: self.duration("recording.flush-interval-ms", flush_ms, 1e6)?,
            queue_capacity: r.queue_capacity,
            on_failure: r.on_failure,
            mode,
        }))
    }

    fn metrics(&self, m: &RawMetrics) -> Result<MetricsConfig, ConfigError> {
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
        Ok(MetricsConfig {
            stats_interval: self.duration(
                "metrics.stats-interval-ms",
                self.positive("metrics.stats-interval-ms", m.stats_interval_ms)?,
                1e6,
            )?,
            log_interval: self.duration(
                "metrics.log-interval-s",
                self.positive("metrics.log-interval-s", m.log_interval_s)?,
                1e9,
            )?,
            prometheus,
        })
    }
}
