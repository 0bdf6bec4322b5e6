//! Snapshots of the directions' metrics and the three ways they leave the
//! gateway: the iceoryx2 stats message, the JSON snapshot (recorded on
//! `/stats`) and the Prometheus text. The counters are one struct,
//! [`DirectionCounters`], in all three.

use std::fmt::Write as _;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use iceoryx2::prelude::*;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::counters::DirectionCounters;
use crate::direction::Direction;
use tactile_signal::MAX_CHANNELS;

/// One direction as published on the stats service.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tactile.DirectionStats.v4")]
pub struct DirectionStatsWire {
    /// Side code of the stream.
    pub side: u32,
    /// 1 while a stream is tracked.
    pub active: u32,
    /// The direction's counters.
    pub counters: DirectionCounters,
    /// See [`DirectionStats`].
    pub residence_p50_ns: u64,
    /// See [`DirectionStats`].
    pub residence_p99_ns: u64,
    /// See [`DirectionStats`].
    pub substitution_delay_p50_ns: u64,
    /// See [`DirectionStats`].
    pub substitution_delay_p99_ns: u64,
    /// Channels in use.
    pub channel_count: u32,
    /// Padding.
    pub reserved: u32,
    /// Scored substitutions per channel.
    pub scored: [u64; MAX_CHANNELS],
    /// Online `acc_range` per channel (NaN before the first score).
    pub acc_range: [f64; MAX_CHANNELS],
    /// Online RMSE per channel (NaN before the first score).
    pub rmse: [f64; MAX_CHANNELS],
    /// RMSE of the shadow hold on the same samples (NaN before the first score).
    pub hold_rmse: [f64; MAX_CHANNELS],
}

/// Counters of the gateway outside its two directions.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
pub struct GatewayCounters {
    /// Output samples iceoryx2 refused to publish, operator then robot stream.
    pub publish_errors: [u64; 2],
    /// Records the recorder dropped (its queue full, or the writer failed).
    pub records_dropped: u64,
    /// 1 once the recorder has failed: nothing is recorded after.
    pub recorder_failed: u64,
    /// SIGHUP reloads that failed (a refused bundle, or a panic while building).
    pub reload_failures: u64,
    /// Samples on an input from a publisher other than the one before it
    /// (a restarted peer, or a second publisher), operator then robot input.
    pub publisher_changes: [u64; 2],
    /// The link to the other site (all 0 without one).
    pub link: LinkCounters,
    /// Records the live view dropped (its queue full).
    pub live_dropped: u64,
    /// Viewers connected to the live view now.
    pub live_clients: u64,
}

/// What crossed the link to the other site.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
pub struct LinkCounters {
    /// Samples received from the other site and handed to the direction.
    pub received: u64,
    /// Payloads on the key expression that are not a wire sample (wrong
    /// length, unknown version): dropped before the direction.
    pub rejected: u64,
    /// Samples dropped because the loop had not taken the ones before
    /// (`link.queue-capacity` full: a flood).
    pub dropped: u64,
    /// Samples refused because their site announced another
    /// `link.low-latency` than this site's.
    pub mismatched: u64,
    /// Local samples relayed onto the link.
    pub relayed: u64,
    /// Local samples Zenoh refused to send.
    pub relay_errors: u64,
    /// 1 while the other site consumes the relayed stream.
    pub remote_consumer: u64,
}

impl GatewayCounters {
    /// Name, help text and value of each, for the Prometheus export.
    fn exported(&self) -> [(&'static str, &'static str, u64); 16] {
        [
            (
                "publish_errors_operator",
                "Operator-stream outputs iceoryx2 refused to publish.",
                self.publish_errors[0],
            ),
            (
                "publish_errors_robot",
                "Robot-stream outputs iceoryx2 refused to publish.",
                self.publish_errors[1],
            ),
            (
                "records_dropped",
                "Records the recorder dropped (queue full or writer failed).",
                self.records_dropped,
            ),
            (
                "recorder_failed",
                "1 once the recorder failed; nothing is recorded after.",
                self.recorder_failed,
            ),
            (
                "reload_failures",
                "Predictor reloads that failed.",
                self.reload_failures,
            ),
            (
                "publisher_changes_operator",
                "Operator-input samples from a publisher other than the previous one.",
                self.publisher_changes[0],
            ),
            (
                "publisher_changes_robot",
                "Robot-input samples from a publisher other than the previous one.",
                self.publisher_changes[1],
            ),
            (
                "link_received",
                "Samples received from the other site.",
                self.link.received,
            ),
            (
                "link_rejected",
                "Payloads from the other site that are not a wire sample.",
                self.link.rejected,
            ),
            (
                "link_dropped",
                "Samples from the other site dropped with the link queue full.",
                self.link.dropped,
            ),
            (
                "link_mismatched",
                "Samples refused from a site whose link.low-latency differs from this site's.",
                self.link.mismatched,
            ),
            (
                "link_relayed",
                "Local samples relayed to the other site.",
                self.link.relayed,
            ),
            (
                "link_relay_errors",
                "Local samples the link refused to send.",
                self.link.relay_errors,
            ),
            (
                "link_remote_consumer",
                "1 while the other site consumes the relayed stream.",
                self.link.remote_consumer,
            ),
            (
                "live_dropped",
                "Records the live view dropped with its queue full.",
                self.live_dropped,
            ),
            (
                "live_clients",
                "Viewers connected to the live view.",
                self.live_clients,
            ),
        ]
    }
}

impl LinkCounters {
    /// One log line.
    pub fn summary_line(&self) -> String {
        format!(
            "link: received {} rejected {} dropped {} mismatched {} | relayed {} (refused {}) | the other site consumes it: {}",
            self.received,
            self.rejected,
            self.dropped,
            self.mismatched,
            self.relayed,
            self.relay_errors,
            if self.remote_consumer == 1 {
                "yes"
            } else {
                "no"
            }
        )
    }
}

/// The message of the iceoryx2 stats service.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tactile.GatewayStats.v8")]
pub struct StatsMessage {
    /// Nanoseconds since the gateway started.
    pub uptime_ns: u64,
    /// The gateway's own counters.
    pub gateway: GatewayCounters,
    /// Operator → robot, then robot → operator.
    pub directions: [DirectionStatsWire; 2],
}

/// The online accuracy of one channel's substitutes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ChannelAccuracy {
    /// Channel name.
    pub name: String,
    /// Scored substitutions.
    pub scored: u64,
    /// Online `acc_range`.
    pub acc_range: Option<f64>,
    /// Online `acc_rel`.
    pub acc_rel: Option<f64>,
    /// Online RMSE.
    pub rmse: Option<f64>,
    /// RMSE of the shadow zero-order hold on the same samples: what holding
    /// the last real sample would have scored.
    pub hold_rmse: Option<f64>,
    /// `rmse / hold_rmse` (below 1: the substitutes beat the hold).
    pub rmse_vs_hold: Option<f64>,
    /// Coverage of the 95 % interval.
    pub coverage95: Option<f64>,
    /// Mean NLPD.
    pub nlpd: Option<f64>,
    /// Scored within range (the numerator of `acc_range`).
    pub hits_range: u64,
}

/// A snapshot of one direction's metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct DirectionStats {
    /// `operator` or `robot`: whose samples.
    pub side: String,
    /// Whether a stream is tracked.
    pub active: bool,
    /// The leading predictor.
    pub predictor: String,
    /// The counters (flattened into the JSON object).
    #[serde(flatten)]
    pub counters: DirectionCounters,
    /// Substitutes whose truth has not arrived ([`DirectionCounters::lost`]).
    pub lost: u64,
    /// Real sample residence in the gateway, p50, ns.
    pub residence_p50_ns: u64,
    /// Real sample residence, p99, ns.
    pub residence_p99_ns: u64,
    /// Real sample residence, max, ns.
    pub residence_max_ns: u64,
    /// In-order real sample, subscriber to published, p50, ns.
    pub forward_p50_ns: u64,
    /// In-order real sample, subscriber to published, p99, ns.
    pub forward_p99_ns: u64,
    /// Missed deadline to substitute published, p50, ns.
    pub substitution_delay_p50_ns: u64,
    /// Missed deadline to substitute published, p99, ns.
    pub substitution_delay_p99_ns: u64,
    /// Missed deadline to substitute published, max, ns.
    pub substitution_delay_max_ns: u64,
    /// Substitutes published since the previous snapshot.
    pub interval_substitutions: u64,
    /// Missed deadline to substitute published since the previous snapshot, p50, ns.
    pub interval_substitution_delay_p50_ns: u64,
    /// The same, p99, ns.
    pub interval_substitution_delay_p99_ns: u64,
    /// Mean online `acc_range` over scored channels.
    pub mean_acc_range: Option<f64>,
    /// Mean of the channels' `rmse / hold_rmse`.
    pub mean_rmse_vs_hold: Option<f64>,
    /// Per-channel scores.
    pub channels: Vec<ChannelAccuracy>,
}

/// A snapshot of the whole gateway.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StatsSnapshot {
    /// Nanoseconds since start.
    pub uptime_ns: u64,
    /// The gateway's own counters.
    pub gateway: GatewayCounters,
    /// Operator → robot, then robot → operator.
    pub directions: Vec<DirectionStats>,
}

impl DirectionStats {
    /// Reads a direction's metrics.
    pub fn of(d: &Direction) -> DirectionStats {
        let m = d.metrics();
        let schema = &d.params().schema;
        let channels = d
            .score()
            .channels()
            .iter()
            .zip(&schema.channels)
            .map(|(s, c)| ChannelAccuracy {
                name: c.name.clone(),
                scored: s.count,
                acc_range: s.acc_range(),
                acc_rel: s.acc_rel(),
                rmse: s.rmse(),
                hold_rmse: s.hold_rmse(),
                rmse_vs_hold: s.rmse_vs_hold(),
                coverage95: s.coverage95(),
                nlpd: s.nlpd(),
                hits_range: s.hits_range,
            })
            .collect();
        DirectionStats {
            side: d.side().name().to_owned(),
            active: d.is_active(),
            predictor: d.predictor_id().label().to_owned(),
            counters: m.counters,
            lost: m.counters.lost(),
            residence_p50_ns: m.residence_ns.value_at_quantile(0.5),
            residence_p99_ns: m.residence_ns.value_at_quantile(0.99),
            residence_max_ns: m.residence_ns.max(),
            forward_p50_ns: m.forward_ns.value_at_quantile(0.5),
            forward_p99_ns: m.forward_ns.value_at_quantile(0.99),
            substitution_delay_p50_ns: m.substitution_delay_ns.value_at_quantile(0.5),
            substitution_delay_p99_ns: m.substitution_delay_ns.value_at_quantile(0.99),
            substitution_delay_max_ns: m.substitution_delay_ns.max(),
            interval_substitutions: m.interval_substitution_delay_ns.len(),
            interval_substitution_delay_p50_ns: m
                .interval_substitution_delay_ns
                .value_at_quantile(0.5),
            interval_substitution_delay_p99_ns: m
                .interval_substitution_delay_ns
                .value_at_quantile(0.99),
            mean_acc_range: d.score().mean_acc_range(),
            mean_rmse_vs_hold: d.score().mean_rmse_vs_hold(),
            channels,
        }
    }

    fn wire(&self, d: &Direction) -> DirectionStatsWire {
        let mut w = DirectionStatsWire {
            side: u32::from(d.side().as_u8()),
            active: u32::from(self.active),
            counters: self.counters,
            residence_p50_ns: self.residence_p50_ns,
            residence_p99_ns: self.residence_p99_ns,
            substitution_delay_p50_ns: self.substitution_delay_p50_ns,
            substitution_delay_p99_ns: self.substitution_delay_p99_ns,
            channel_count: self.channels.len() as u32,
            reserved: 0,
            scored: [0; MAX_CHANNELS],
            acc_range: [f64::NAN; MAX_CHANNELS],
            rmse: [f64::NAN; MAX_CHANNELS],
            hold_rmse: [f64::NAN; MAX_CHANNELS],
        };
        for (i, c) in self.channels.iter().enumerate().take(MAX_CHANNELS) {
            w.scored[i] = c.scored;
            w.acc_range[i] = c.acc_range.unwrap_or(f64::NAN);
            w.rmse[i] = c.rmse.unwrap_or(f64::NAN);
            w.hold_rmse[i] = c.hold_rmse.unwrap_or(f64::NAN);
        }
        w
    }

    /// The one-line log summary.
    pub fn summary_line(&self) -> String {
        let pct = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{:.1}%", 100.0 * v));
        let c = &self.counters;
        format!(
            "{side}: rx {rx} on-time {ot} late {late} substituted {sub} (held {held}) lost {lost} dup {dup} malformed {mal} \
             | acc_range {acc} rmse/hold {vs_hold} ({scored} scored) | forward p50 {fp50:.1}us p99 {fp99:.1}us | reorder wait p99 {rp99:.1}us | substitution p50 {sp50:.1}us p99 {sp99:.1}us | {pred}",
            side = self.side,
            rx = c.received,
            ot = c.on_time,
            late = c.late,
            sub = c.substituted,
            held = c.held,
            lost = self.lost,
            dup = c.duplicates,
            mal = c.malformed_total(),
            acc = pct(self.mean_acc_range),
            vs_hold = self
                .mean_rmse_vs_hold
                .map_or("-".to_owned(), |r| format!("{r:.3}")),
            scored = c.late_scored,
            fp50 = self.forward_p50_ns as f64 / 1e3,
            fp99 = self.forward_p99_ns as f64 / 1e3,
            sp50 = self.substitution_delay_p50_ns as f64 / 1e3,
            rp99 = self.residence_p99_ns as f64 / 1e3,
            sp99 = self.substitution_delay_p99_ns as f64 / 1e3,
            pred = self.predictor,
        )
    }
}

impl StatsSnapshot {
    /// Reads both directions.
    pub fn of(
        uptime_ns: u64,
        gateway: GatewayCounters,
        directions: &[Direction; 2],
    ) -> StatsSnapshot {
        StatsSnapshot {
            uptime_ns,
            gateway,
            directions: directions.iter().map(DirectionStats::of).collect(),
        }
    }

    /// The stats service message.
    pub fn wire(&self, directions: &[Direction; 2]) -> StatsMessage {
        StatsMessage {
            uptime_ns: self.uptime_ns,
            gateway: self.gateway,
            directions: [
                self.directions[0].wire(&directions[0]),
                self.directions[1].wire(&directions[1]),
            ],
        }
    }

    /// Prometheus text exposition format, version 0.0.4: every counter of
    /// [`DirectionCounters`] as `tactile_<name>_total{side}`, the malformed
    /// counters by reason, the latency quantiles and the online scores.
    pub fn prometheus(&self) -> String {
        let mut out = String::new();
        let scalars: Vec<Vec<u64>> = self
            .directions
            .iter()
            .map(|d| d.counters.scalars().collect())
            .collect();
        for (i, (name, help)) in DirectionCounters::SCALARS.iter().enumerate() {
            counter_header(&mut out, name, help);
            for (d, values) in self.directions.iter().zip(&scalars) {
                let _ = writeln!(
                    out,
                    "tactile_{name}_total{{side=\"{}\"}} {}",
                    d.side, values[i]
                );
            }
        }
        for (name, help, value) in self.gateway.exported() {
            counter_header(&mut out, name, help);
            let _ = writeln!(out, "tactile_{name}_total {value}");
        }
        counter_header(
            &mut out,
            "lost",
            "Substitutes whose true sample has not arrived.",
        );
        for d in &self.directions {
            let _ = writeln!(out, "tactile_lost_total{{side=\"{}\"}} {}", d.side, d.lost);
        }
        counter_header(
            &mut out,
            "malformed",
            "Malformed samples rejected, by reason.",
        );
        for d in &self.directions {
            for (reason, n) in d.counters.malformed_by_reason() {
                let _ = writeln!(
                    out,
                    "tactile_malformed_total{{side=\"{}\",reason=\"{reason}\"}} {n}",
                    d.side
                );
            }
        }
        let gauges: [Gauge; 3] = [
            (
                "residence_seconds",
                "Real sample arrival to publication, reorder wait included",
                |d| (d.residence_p50_ns, d.residence_p99_ns),
            ),
            (
                "forward_seconds",
                "In-order real sample, subscriber to published",
                |d| (d.forward_p50_ns, d.forward_p99_ns),
            ),
            (
                "substitution_delay_seconds",
                "Missed deadline to substitute published",
                |d| (d.substitution_delay_p50_ns, d.substitution_delay_p99_ns),
            ),
        ];
        for (name, help, get) in gauges {
            let _ = writeln!(out, "# HELP tactile_{name} {help}.");
            let _ = writeln!(out, "# TYPE tactile_{name} gauge");
            for d in &self.directions {
                let (p50, p99) = get(d);
                let _ = writeln!(
                    out,
                    "tactile_{name}{{side=\"{}\",quantile=\"0.5\"}} {:e}",
                    d.side,
                    p50 as f64 * 1e-9
                );
                let _ = writeln!(
                    out,
                    "tactile_{name}{{side=\"{}\",quantile=\"0.99\"}} {:e}",
                    d.side,
                    p99 as f64 * 1e-9
                );
            }
        }
        let scores: [Score; 4] = [
            (
                "acc_range",
                "Online acc_range of scored substitutions",
                |c| c.acc_range,
            ),
            ("rmse", "Online RMSE of scored substitutions", |c| c.rmse),
            (
                "hold_rmse",
                "Online RMSE of the shadow hold on the same samples",
                |c| c.hold_rmse,
            ),
            (
                "rmse_vs_hold",
                "Online RMSE of the substitutions over the shadow hold's",
                |c| c.rmse_vs_hold,
            ),
        ];
        for (name, help, get) in scores {
            let _ = writeln!(out, "# HELP tactile_online_{name} {help}.");
            let _ = writeln!(out, "# TYPE tactile_online_{name} gauge");
            for d in &self.directions {
                for c in &d.channels {
                    if let Some(v) = get(c) {
                        let _ = writeln!(
                            out,
                            "tactile_online_{name}{{side=\"{}\",channel=\"{}\"}} {v}",
                            d.side, c.name
                        );
                    }
                }
            }
        }
        out
    }
}

fn counter_header(out: &mut String, name: &str, help: &str) {
    let _ = writeln!(out, "# HELP tactile_{name}_total {help}");
    let _ = writeln!(out, "# TYPE tactile_{name}_total counter");
}

/// A p50/p99 gauge pair: name, help, reader.
type Gauge = (
    &'static str,
    &'static str,
    fn(&DirectionStats) -> (u64, u64),
);
/// A per-channel score gauge: name, help, reader.
type Score = (
    &'static str,
    &'static str,
    fn(&ChannelAccuracy) -> Option<f64>,
);

/// Serves the latest Prometheus text on a loopback address.
///
/// Written on `std::net` rather than an HTTP crate: the endpoint answers one
/// fixed document to `GET /metrics` and must not pull an async runtime into a
/// latency-critical daemon; a blocking accept loop on its own thread is all
/// it needs.
#[derive(Debug)]
pub struct PrometheusEndpoint {
    text: Arc<Mutex<String>>,
    stop: Arc<AtomicBool>,
    addr: SocketAddr,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl PrometheusEndpoint {
    /// Binds `addr` and starts serving.
    pub fn start(addr: SocketAddr) -> std::io::Result<PrometheusEndpoint> {
        let listener = TcpListener::bind(addr)?;
        let addr = listener.local_addr()?;
        listener.set_nonblocking(true)?;
        let text = Arc::new(Mutex::new(String::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (t, s) = (text.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("prometheus".into())
            .spawn(move || serve(&listener, &t, &s))?;
        Ok(PrometheusEndpoint {
            text,
            stop,
            addr,
            thread: Some(thread),
        })
    }

    /// The bound address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Replaces the served document.
    pub fn update(&self, text: String) {
        if let Ok(mut t) = self.text.lock() {
            *t = text;
        }
    }
}

impl Drop for PrometheusEndpoint {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn serve(listener: &TcpListener, text: &Mutex<String>, stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((mut stream, _)) => {
                let _ = stream.set_nonblocking(false);
                let _ = stream.set_read_timeout(Some(Duration::from_millis(500)));
                let mut request = [0u8; 2048];
                let n = stream.read(&mut request).unwrap_or(0);
                let head = String::from_utf8_lossy(&request[..n]);
                let response = if head.starts_with("GET /metrics ") || head.starts_with("GET / ") {
                    let body = text.lock().map(|t| t.clone()).unwrap_or_default();
                    format!(
                        "HTTP/1.1 200 OK\r\nContent-Type: text/plain; version=0.0.4\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
                        body.len()
                    )
                } else {
                    "HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"
                        .to_owned()
                };
                let _ = stream.write_all(response.as_bytes());
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}
