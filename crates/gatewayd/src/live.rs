//! The live view: the recording's channels served over the Foxglove
//! WebSocket protocol (`[live]`), so Foxglove (and `deploy/foxglove-layout.json`)
//! shows a running gateway as it shows its recordings.
//!
//! The forwarding loop pays one clock comparison per sample and, for the
//! few that pass the decimation (`rate-hz` per sample topic), a non-blocking
//! hand-over to a bounded queue; a full queue drops and counts. The
//! server's thread and its tokio worker (the `foxglove` crate's server)
//! inherit the gateway's worker CPUs. Topics, encodings and schemas are the
//! recording's ([`tactile_signal::sample_schema`] on the sample topics, the
//! JSON Schemas of [`EventRecord`](crate::EventRecord) and
//! [`StatsSnapshot`](crate::StatsSnapshot)); events and stats are never
//! decimated.

use std::cell::Cell;
use std::sync::Arc;
use std::sync::mpsc::Receiver;

use foxglove::{
    ChannelBuilder, Context, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};
use tactile_signal::{
    EVENTS_TOPIC, JSON_ENCODING, JSON_SCHEMA_ENCODING, JsonSchema, SAMPLE_ENCODING,
    SAMPLE_SCHEMA_ENCODING, STATS_TOPIC, SampleTopic, sample_schema,
};

use crate::config::LiveConfig;
use crate::events::EventRecord;
use crate::metrics::StatsSnapshot;
use crate::observers::{Handoff, Observed};
use crate::record::{EVENTS_SCHEMA, STATS_SCHEMA, json_schema};

/// The live server could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LiveError {
    /// The server's runtime or thread could not be created.
    #[error("cannot start the live view's thread: {0}")]
    Thread(#[source] std::io::Error),
    /// The Foxglove server refused (the address in use, say).
    #[error("cannot serve the live view on {addr}: {message}")]
    Serve {
        /// `live.listen`.
        addr: std::net::SocketAddr,
        /// The `foxglove` crate's error.
        message: String,
    },
}

/// The running live view, owned by the gateway.
pub struct LiveView {
    handoff: Handoff,
    period_ns: u64,
    next_ns: [Cell<u64>; 4],
    server: Option<WebSocketServerHandle>,
    port: u16,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl std::fmt::Debug for LiveView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveView")
            .field("port", &self.port)
            .field("period_ns", &self.period_ns)
            .finish_non_exhaustive()
    }
}

impl LiveView {
    /// Starts the server on `config.listen`; `channel_names` (operator then
    /// robot) label the sample topics as in a recording.
    pub fn start(
        config: &LiveConfig,
        channel_names: &[Vec<String>; 2],
    ) -> Result<LiveView, LiveError> {
        let addr = config.listen;
        let serve_err = |e: &dyn std::fmt::Display| LiveError::Serve {
            addr,
            message: e.to_string(),
        };
        // One worker: the server moves a few hundred messages a second.
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("live-server")
            .enable_all()
            .build()
            .map_err(LiveError::Thread)?;
        let context = Context::new();
        let sample_channel = |topic: SampleTopic| {
            let names = &channel_names[usize::from(topic.side().as_u8())];
            let schema = sample_schema(topic.side(), names);
            let mut builder = ChannelBuilder::new(topic.topic())
                .message_encoding(SAMPLE_ENCODING)
                .schema(Schema::new(
                    schema.name,
                    SAMPLE_SCHEMA_ENCODING,
                    schema.definition.into_bytes(),
                ))
                .context(&context)
                .add_metadata("side", topic.side().name());
            if !names.is_empty() {
                builder = builder.add_metadata(tactile_signal::CHANNELS_METADATA, &names.join(","));
            }
            builder.build_raw().map_err(|e| serve_err(&e))
        };
        let [a, b, c, d] = SampleTopic::ALL.map(sample_channel);
        let samples = [a?, b?, c?, d?];
        let json = |topic: &str, schema: JsonSchema| {
            ChannelBuilder::new(topic)
                .message_encoding(JSON_ENCODING)
                .schema(Schema::new(
                    schema.name,
                    JSON_SCHEMA_ENCODING,
                    schema.schema.into_bytes(),
                ))
                .context(&context)
                .build_raw()
                .map_err(|e| serve_err(&e))
        };
        let events = json(EVENTS_TOPIC, json_schema::<EventRecord>(EVENTS_SCHEMA))?;
        let stats = json(STATS_TOPIC, json_schema::<StatsSnapshot>(STATS_SCHEMA))?;
        let server = WebSocketServer::new()
            .name("tactile gatewayd")
            .bind(addr.ip().to_string(), addr.port())
            .context(&context)
            .tokio_runtime(runtime.handle())
            .start_blocking()
            .map_err(|e| serve_err(&e))?;
        let port = server.port();
        let (handoff, rx) = Handoff::new(config.queue_capacity);
        let channels = Channels {
            samples,
            events,
            stats,
            _context: context,
        };
        let thread = std::thread::Builder::new()
            .name("live".into())
            .spawn(move || {
                send_loop(&rx, &channels);
                // The runtime ends with the thread, after the last record.
                drop(runtime);
            })
            .map_err(LiveError::Thread)?;
        tracing::info!(
            "live view on ws://{}:{port} (Foxglove WebSocket protocol)",
            addr.ip()
        );
        Ok(LiveView {
            handoff,
            period_ns: (1e9 / config.rate_hz) as u64,
            next_ns: Default::default(),
            server: Some(server),
            port,
            thread: Some(thread),
        })
    }

    /// The port the server listens on (the configured one, or the one the
    /// OS chose for port 0).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Viewers connected now.
    pub fn clients(&self) -> u64 {
        self.server.as_ref().map_or(0, |s| s.client_count() as u64)
    }

    /// Records dropped because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.handoff.dropped()
    }

    /// Whether a sample of `topic` at `log_ns` goes to the viewers: the
    /// topic's previous one sent is a decimation period old.
    pub(crate) fn takes(&self, topic: SampleTopic, log_ns: u64) -> bool {
        let next = &self.next_ns[topic.index()];
        if log_ns < next.get() {
            return false;
        }
        next.set(log_ns.saturating_add(self.period_ns));
        true
    }

    /// Queues a record for the server's thread.
    pub(crate) fn send(&self, record: Observed) {
        self.handoff.send(record);
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        // The server's tasks end with its runtime, when the thread ends.
        if let Some(server) = self.server.take() {
            server.stop().detach_all();
        }
        self.handoff.close();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

struct Channels {
    samples: [Arc<RawChannel>; 4],
    events: Arc<RawChannel>,
    stats: Arc<RawChannel>,
    // The channels and the server are registered with it; it lives as long.
    _context: Arc<Context>,
}

fn send_loop(rx: &Receiver<Observed>, channels: &Channels) {
    let log = |channel: &RawChannel, log_ns: u64, bytes: &[u8]| {
        // Nothing to encode for a channel no viewer subscribes to.
        if channel.has_sinks() {
            let meta = foxglove::PartialMetadata {
                log_time: Some(log_ns),
            };
            channel.log_with_meta(bytes, meta);
        }
    };
    for record in rx {
        match record {
            Observed::Sample {
                topic,
                log_ns,
                sample,
            } => log(
                &channels.samples[topic.index()],
                log_ns,
                &sample.to_le_bytes(),
            ),
            Observed::Event { log_ns, value } => {
                log(&channels.events, log_ns, value.to_string().as_bytes());
            }
            Observed::Stats { log_ns, value } => {
                log(&channels.stats, log_ns, value.to_string().as_bytes());
            }
        }
    }
}
