//! tactile-gatewayd: the edge gateway that keeps haptic teleoperation usable
//! when samples are late or lost.
//!
//! Two streams pass through the gateway over iceoryx2 publish-subscribe, each
//! at one sample per period `T` (1 ms): operator → robot (commands) and
//! robot → operator (force feedback). For every direction the gateway
//! expects sequence `s` by the deadline
//!
//! ```text
//! d(s) = a + (s − s₀)·T + slack,    a = min over recent arrivals of (t_arrival(k) − (k − s₀)·T)
//! ```
//!
//! and publishes, strictly in sequence order and exactly once per sequence
//! number, either the real sample or, when `d(s)` passes, a prediction
//! flagged `PREDICTED` (with the predictor's id and variance). A true sample
//! that arrives after its substitute is not forwarded (unless configured);
//! it corrects the predictor's history and scores the substitute
//! (`acc_range`: `|ŷ − y| ≤ 0.1·range`, `acc_rel`, RMSE, coverage, NLPD).
//! Duplicates are dropped, overtaking samples wait in a bounded reorder
//! buffer, malformed samples are rejected by reason and treated as missing.
//! After `N` consecutive substitutions (the budget, restored only by a run of
//! real samples), when a prediction is not finite, or when the predicted
//! variance exceeds a bound, the safety hold keeps the position, zeroes the
//! velocity and ramps the force linearly to zero (`HELD`, `DECAYED`), and
//! ramps back out when real samples return. A stream silent for the stream
//! timeout ends with one sample in that safe state. Every output passes one
//! gate, the per-channel envelope: finite, within absolute bounds, and within
//! a largest change from the previous output; a real sample outside the
//! envelope is rejected as malformed.
//!
//! The per-direction logic ([`Direction`]) never reads a clock, so it can be
//! driven deterministically:
//!
//! ```
//! use tactile_gatewayd::{
//!     Direction, DirectionEvent, DirectionParams, DirectionSink, Envelope, SafetyParams,
//!     StreamParams,
//! };
//! use tactile_predictor::ZeroOrderHold;
//! use tactile_signal::{Sample, SampleFlags, Schema, Side};
//!
//! #[derive(Default)]
//! struct Out(Vec<Sample>);
//! impl DirectionSink for Out {
//!     fn publish(&mut self, s: &Sample) { self.0.push(*s) }
//!     fn record_input(&mut self, _: u64, _: &Sample) {}
//!     fn record_output(&mut self, _: u64, _: &Sample) {}
//!     fn event(&mut self, _: u64, _: DirectionEvent) {}
//! }
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let schema = Schema::paper_default(Side::Operator);
//! let n = schema.len();
//! let params = DirectionParams {
//!     stream: StreamParams {
//!         period_ns: 1_000_000, slack_ns: 500_000, stream_timeout_ns: 100_000_000,
//!         reorder_capacity: 8, score_window: 64, forward_late: false, predict_ahead: true,
//!         resync_gap: 1000, anchor_window: 1000,
//!     },
//!     safety: SafetyParams {
//!         max_predictions: 50, recover_samples: 20, variance_limit: 1.0,
//!         force_ramp_ns: 50_000_000, release_ramp_ns: 20_000_000,
//!         envelope: schema.channels.iter()
//!             .map(|c| Envelope { min: -c.limit, max: c.limit, max_step: 0.5 * c.limit })
//!             .collect(),
//!     },
//!     accuracy_range: vec![1.0; n],
//!     schema,
//! };
//! let mut dir = Direction::new(params, Box::new(ZeroOrderHold::new(n, 32)?));
//! let mut out = Out::default();
//! let values = vec![0.1; n];
//! let first = Sample::real(Side::Operator, 0, 0, &values)?;
//! dir.on_sample(0, &first, &mut out);
//! dir.poll(1_600_000, &mut out); // sequence 1 missed its deadline at 1.5 ms
//! assert_eq!(out.0.len(), 2);
//! assert_eq!(out.0[1].sequence, 1);
//! assert!(out.0[1].sample_flags().contains(SampleFlags::PREDICTED));
//! # Ok(())
//! # }
//! ```
//!
//! The binary `gatewayd` wires two directions to iceoryx2 ([`Gateway`]) or,
//! when the operator and the robot are at two sites, one direction's input
//! and the other's output to the other site's gateway over Zenoh ([`Link`]:
//! each direction is predicted at its receiving edge),
//! records every session to MCAP ([`SessionRecorder`]: sample topics under
//! a ROS 1 schema of their own bytes, `/events` ([`EventRecord`]) and
//! `/stats` with JSON Schemas, so Foxglove decodes them; [`foxglove_layout`]
//! lays them out), serves the same channels live over the Foxglove
//! WebSocket protocol ([`LiveView`], `[live]`), publishes its
//! counters ([`DirectionCounters`]) and latencies on an iceoryx2 service and
//! as Prometheus text ([`StatsSnapshot`]); the binary
//! `peer` plays the operator or the robot ([`run_peer`]).

#![deny(missing_docs)]
// Only three modules speak to the kernel directly: the clock (clock_gettime
// and a timerfd) and the wake-up (an eventfd), which no maintained crate
// offers as iceoryx2 WaitSet sources, and the realtime settings (affinity,
// SCHED_FIFO, mlockall); everything else stays safe Rust, but for one
// function that writes the environment before threads exist
// ([`ask_for_one_zenoh_worker`]).
#![deny(unsafe_code)]

#[allow(unsafe_code)]
mod clock;
mod config;
mod control;
mod counters;
mod describe;
mod direction;
mod events;
mod gateway;
mod ipc;
mod layout;
mod link;
mod live;
mod metrics;
mod observers;
mod peer;
mod ports;
mod predictors;
#[allow(unsafe_code)]
mod realtime;
mod record;
mod reload;
mod score;
mod service;
mod sink;
#[allow(unsafe_code)]
mod wakeup;

pub use clock::{DeadlineTimer, monotonic_ns, wall_ns};
pub use config::{
    Config, ConfigError, DemoConfig, DirectionConfig, LinkConfig, LinkMode, LiveConfig,
    MetricsConfig, RecorderPolicy, RecordingConfig, Services, TlsConfig, WaitStrategy,
};
pub use control::{Control, ExitReason};
pub use counters::{DirectionCounters, REJECT_REASONS};
pub use describe::describe;
pub use direction::{
    Direction, DirectionEvent, DirectionMetrics, DirectionParams, DirectionSink, Envelope,
    REJECT_REPORT_NS, Replay, SWAP_CATCH_UP, SafetyParams, SafetyReason, StreamParams,
};
pub use events::{EventKind, EventRecord};
pub use gateway::{Gateway, GatewayError, Summary};
pub use ipc::{
    IpcError, OUTPUT_PUBLISHERS, SampleReceiver, SampleSender, create_node, stats_service,
};
pub use layout::foxglove_layout;
pub use link::{
    Link, LinkError, ZENOH_RUNTIME, ask_for_one_zenoh_worker, check_zenoh_runtime,
    declare_relay_publisher,
};
pub use live::{LiveError, LiveView};
pub use metrics::{
    ChannelAccuracy, DirectionStats, DirectionStatsWire, GatewayCounters, LinkCounters,
    PrometheusEndpoint, StatsMessage, StatsSnapshot,
};
pub use peer::{PeerError, PeerOptions, PeerReport, TraceSource, run_peer};
pub use predictors::{ChainError, build};
pub use realtime::RealtimeConfig;
pub use record::{
    EVENTS_SCHEMA, RecordError, STATS_SCHEMA, SampleTopic, SessionRecorder, json_schema,
};
pub use score::{ChannelScore, OnlineScore};
