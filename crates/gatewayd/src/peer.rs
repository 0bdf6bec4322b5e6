use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Duration;

use crate::clock::monotonic_ns;
use crate::config::Services;
use crate::ipc::{IpcError, OUTPUT_PUBLISHERS, SampleReceiver, SampleSender, create_node};
use tactile_signal::{
    DelimitedOptions, FormatError, MAX_CHANNELS, Sample, SampleFlags, Schema, Side, Trace,
    read_delimited, read_iotactilesim, read_npy,
};
use tactile_sim::{Fate, Impairment, SimConfig, SimError, Task, simulate};

/// Failures of a peer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PeerError {
    /// iceoryx2 failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The gateway or the other peer did not connect in time.
    #[error("timed out after {waited:?} waiting for {what}")]
    NotConnected {
        /// What was awaited.
        what: String,
        /// How long.
        waited: Duration,
    },
    /// The trace to replay could not be read or simulated.
    #[error("cannot load the {side} trace from {source_name}: {message}")]
    Trace {
        /// The side the peer plays.
        side: Side,
        /// The trace source (`sim:<task>` or a path).
        source_name: String,
        /// What went wrong.
        message: String,
    },
    /// The received samples could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// What a peer does.
#[derive(Debug, Clone)]
pub struct PeerOptions {
    /// The side it plays and the channels it sends (the gateway's schema
    /// of that side): the trace's columns of those names. It receives the
    /// other side's stream.
    pub schema: Schema,
    /// Service names (the gateway's config).
    pub services: Services,
    /// iceoryx2 node name.
    pub node_name: String,
    /// Samples to send.
    pub samples: u64,
    /// Sequence number of the first sample.
    pub start_sequence: u64,
    /// Sample period.
    pub period: Duration,
    /// What is replayed (cycled when `samples` exceeds its length).
    pub trace: TraceSource,
    /// Impairment of the sent stream (the signal crate's link model).
    pub impairment: Impairment,
    /// Seed of the impairment's random streams.
    pub impairment_seed: u64,
    /// The first samples pass unimpaired (the stream's handshake).
    pub clean_start: u64,
    /// Send every k-th sample (after the clean start) malformed instead.
    pub malformed_every: Option<u64>,
    /// Send every k-th sample twice.
    pub duplicate_every: Option<u64>,
    /// Keep receiving this long after the last send.
    pub linger: Duration,
    /// Wait (at most this long) for the gateway and the other peer first.
    pub wait_for_peers: Option<Duration>,
    /// Write what was received to this `.npy` file: one row per sample,
    /// `[sequence, flags, predictor, source_time_ns, receive_time_ns, values[16]]`.
    pub record: Option<PathBuf>,
    /// Write what was sent (before impairment) to this `.npy` file, same layout.
    pub record_sent: Option<PathBuf>,
    /// Added to every `source_time_ns`: a sender whose clock disagrees with
    /// the gateway's host (another site's), which must not matter.
    pub clock_offset_ns: i64,
}

/// What a peer did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PeerReport {
    /// Samples generated.
    pub generated: u64,
    /// Sent (including duplicates and malformed ones).
    pub sent: u64,
    /// Dropped by the impairment.
    pub impaired: u64,
    /// Sent malformed.
    pub malformed: u64,
    /// Received from the gateway.
    pub received: u64,
    /// Received with the PREDICTED flag.
    pub received_predicted: u64,
    /// Stopped by SIGINT/SIGTERM.
    pub interrupted: bool,
}

/// Where a peer's samples come from.
#[derive(Debug, Clone, PartialEq)]
pub enum TraceSource {
    /// The signal crate's bilateral simulator: `task`, drawn from `seed`.
    Simulated {
        /// The task.
        task: Task,
        /// The simulator's seed (both sides of one seed belong together).
        seed: u64,
    },
    /// A recorded trace: an IoTactileSim log (`sDB.txt`, or the directory
    /// holding it), a `.npy` array `(n, 9)`, or a delimited text file with a
    /// header naming the paper schema's channels.
    File(PathBuf),
}

impl TraceSource {
    /// Parses `sim`, `sim:<task>` (a task folder name such as
    /// `TappingMaxStiffnessZ` or `tapping-max-stiffness-z`) or a path.
    pub fn parse(text: &str, default_task: Task, seed: u64) -> Result<TraceSource, String> {
        let task = match text.strip_prefix("sim") {
            Some("") => Some(default_task),
            Some(rest) => match rest.strip_prefix(':') {
                Some(name) => Some(Task::from_name(name).ok_or_else(|| {
                    let known: Vec<&str> = Task::ALL.iter().map(|t| t.folder()).collect();
                    format!("unknown task `{name}` (known: {})", known.join(", "))
                })?),
                None => None,
            },
            None => None,
        };
        Ok(match task {
            Some(task) => TraceSource::Simulated { task, seed },
            None => TraceSource::File(PathBuf::from(text)),
        })
    }

    fn name(&self) -> String {
        match self {
            TraceSource::Simulated { task, seed } => format!("sim:{} (seed {seed})", task.folder()),
            TraceSource::File(path) => path.display().to_string(),
        }
    }

    /// The side's trace as `schema`'s columns, at least `samples` long for
    /// the simulator (a file is cycled by the caller). The simulator and an
    /// IoTactileSim log have the paper's nine channels; a schema of fewer
    /// takes its view of them (a 1-DOF side is their `x` channels).
    pub fn load(
        &self,
        schema: &Schema,
        samples: u64,
        period: Duration,
    ) -> Result<Trace, PeerError> {
        let side = schema.side;
        let fail = |message: String| PeerError::Trace {
            side,
            source_name: self.name(),
            message,
        };
        let trace = match self {
            TraceSource::Simulated { task, seed } => {
                let config = SimConfig {
                    rate_hz: 1.0 / period.as_secs_f64(),
                    ..SimConfig::default()
                };
                let seconds = (samples.max(1) as f64 + 1.0) * period.as_secs_f64();
                let sim = simulate(*task, &config, seconds, *seed)
                    .map_err(|e: SimError| fail(e.to_string()))?;
                sim.pair.side(side).clone()
            }
            TraceSource::File(path) => {
                let read = |r: Result<Trace, FormatError>| r.map_err(|e| fail(e.to_string()));
                let is_log_dir = path.is_dir() && path.join("sDB.txt").is_file();
                let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
                if is_log_dir {
                    read(read_iotactilesim(path.join("sDB.txt")))?
                } else if name.eq_ignore_ascii_case("sDB.txt") {
                    read(read_iotactilesim(path))?
                } else if name.ends_with(".npy") {
                    read(read_npy(path, schema, 1.0 / period.as_secs_f64(), 0))?
                } else {
                    read(read_delimited(path, schema, &DelimitedOptions::default()))?
                }
            }
        };
        if trace.side() != side {
            return Err(fail(format!(
                "it holds the {} side, this peer plays the {side}",
                trace.side()
            )));
        }
        let trace = if trace.schema.names().eq(schema.names()) {
            trace
        } else {
            trace.view(schema).map_err(|e| fail(e.to_string()))?
        };
        if trace.channels() != schema.len() || trace.is_empty() {
            return Err(fail(format!(
                "{} samples of {} channels; the {side} schema has {}",
                trace.len(),
                trace.channels(),
                schema.len()
            )));
        }
        Ok(trace)
    }
}

/// Sample `k` of the replay: the trace cycled, values as the wire carries them.
fn replay_row(trace: &Trace, k: u64, out: &mut [f64; MAX_CHANNELS]) {
    let row = trace.row((k % trace.len() as u64) as usize);
    out[..row.len()].copy_from_slice(row);
}

fn row(sample: &Sample, receive_ns: u64) -> [f64; 5 + MAX_CHANNELS] {
    let mut r = [0.0; 5 + MAX_CHANNELS];
    r[0] = sample.sequence as f64;
    r[1] = f64::from(sample.flags);
    r[2] = f64::from(sample.predictor);
    r[3] = sample.source_time_ns as f64;
    r[4] = receive_ns as f64;
    r[5..].copy_from_slice(&sample.values);
    r
}

fn write_npy(path: &PathBuf, rows: &[[f64; 5 + MAX_CHANNELS]]) -> Result<(), PeerError> {
    use npyz::WriterBuilder;
    let fail = |source| PeerError::Write {
        path: path.clone(),
        source,
    };
    let file = BufWriter::new(File::create(path).map_err(fail)?);
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[rows.len() as u64, (5 + MAX_CHANNELS) as u64])
        .writer(file)
        .begin_nd()
        .map_err(fail)?;
    for r in rows {
        writer.extend(r.iter().copied()).map_err(fail)?;
    }
    writer.finish().map_err(fail)
}

/// Plays one side: sends its trace at the real rate through the impairment
/// into the gateway and records what the gateway forwards of the other side.
pub fn run_peer(opts: &PeerOptions) -> Result<PeerReport, PeerError> {
    let schema = &opts.schema;
    let buffer = opts.services.subscriber_buffer;
    let (node, _, _) = create_node(&opts.node_name)?;
    let (inputs, outputs) = (opts.services.input_publishers, OUTPUT_PUBLISHERS);
    let tx = SampleSender::open(&node, opts.services.input(opts.schema.side), buffer, inputs)?;
    let rx = SampleReceiver::open(
        &node,
        opts.services.output(opts.schema.side.opposite()),
        buffer,
        outputs,
    )?;
    let mut report = PeerReport::default();
    let mut received = Vec::new();
    let mut sent_rows = Vec::new();

    if let Some(limit) = opts.wait_for_peers {
        let start = monotonic_ns();
        let own_out = SampleReceiver::open(
            &node,
            opts.services.output(opts.schema.side),
            buffer,
            outputs,
        )
        .map(|r| r.name().to_owned())?;
        loop {
            let gateway_in = tx.subscribers() >= 1;
            let gateway_out = rx.publishers() >= 1;
            // Our own output stream needs the other peer (plus the probe above).
            let other = crate::ipc::sample_service(&node, &own_out, buffer, outputs)
                .map(|s| iceoryx2::prelude::PortFactory::dynamic_config(&s).number_of_subscribers())
                .unwrap_or(0)
                >= 1;
            if gateway_in && gateway_out && other {
                break;
            }
            if monotonic_ns() - start > limit.as_nanos() as u64 {
                return Err(PeerError::NotConnected {
                    what: format!(
                        "the gateway (in: {gateway_in}, out: {gateway_out}) and the other peer ({other})"
                    ),
                    waited: limit,
                });
            }
            if node.wait(Duration::from_millis(5)).is_err() {
                report.interrupted = true;
                return Ok(report);
            }
        }
    }

    let period_ns = opts.period.as_nanos() as u64;
    let trace = opts.trace.load(schema, opts.samples, opts.period)?;
    let mut link = opts.impairment.link(opts.impairment_seed);
    let mut queue: BinaryHeap<Reverse<(u64, u64, u8)>> = BinaryHeap::new();
    let t0 = monotonic_ns() + 1_000_000;
    let mut next_gen = 0u64;
    let mut values = [0.0; MAX_CHANNELS];
    let n = schema.len();
    let end_of_sending =
        |next_gen: u64, queue: &BinaryHeap<_>| next_gen >= opts.samples && queue.is_empty();
    let mut linger_until = None;

    loop {
        let now = monotonic_ns();
        while next_gen < opts.samples && t0 + next_gen * period_ns <= now {
            let k = next_gen;
            next_gen += 1;
            report.generated += 1;
            let gen_ns = t0 + k * period_ns;
            // The handshake samples pass untouched (neither lost nor
            // delayed), so the session starts at the first sequence number.
            let fate = if k < opts.clean_start {
                Fate {
                    sequence: k,
                    delay_ns: Some(0),
                    duplicate_delay_ns: None,
                    held_back: false,
                }
            } else {
                link.transmit()
            };
            if opts.record_sent.is_some() {
                replay_row(&trace, k, &mut values);
                if let Ok(s) = Sample::real(
                    opts.schema.side,
                    opts.start_sequence + k,
                    gen_ns.saturating_add_signed(opts.clock_offset_ns),
                    &values[..n],
                ) {
                    sent_rows.push(row(&s, gen_ns));
                }
            }
            let Some(delay_ns) = fate.delay_ns else {
                report.impaired += 1;
                continue;
            };
            let malformed = k >= opts.clean_start
                && opts
                    .malformed_every
                    .is_some_and(|m| (k + 1).is_multiple_of(m));
            let send_at = gen_ns + delay_ns;
            queue.push(Reverse((send_at, k, u8::from(malformed))));
            if let Some(duplicate_ns) = fate.duplicate_delay_ns {
                queue.push(Reverse((gen_ns + duplicate_ns, k, 0)));
            }
            if opts
                .duplicate_every
                .is_some_and(|m| (k + 1).is_multiple_of(m))
            {
                queue.push(Reverse((send_at + period_ns / 2, k, 0)));
            }
        }
        while let Some(Reverse((at, k, malformed))) = queue.peek().copied() {
            if at > now {
                break;
            }
            queue.pop();
            replay_row(&trace, k, &mut values);
            let gen_ns = t0 + k * period_ns;
            let Ok(mut sample) = Sample::real(
                opts.schema.side,
                opts.start_sequence + k,
                gen_ns.saturating_add_signed(opts.clock_offset_ns),
                &values[..n],
            ) else {
                continue;
            };
            if malformed == 1 {
                sample.values[0] = f64::NAN;
                report.malformed += 1;
            }
            tx.send(&sample)?;
            report.sent += 1;
        }
        while let Some(s) = rx.receive()? {
            report.received += 1;
            if s.sample_flags().contains(SampleFlags::PREDICTED) {
                report.received_predicted += 1;
            }
            if opts.record.is_some() {
                received.push(row(&s, now));
            }
        }
        if end_of_sending(next_gen, &queue) {
            let until = *linger_until.get_or_insert(now + opts.linger.as_nanos() as u64);
            if now >= until {
                break;
            }
        }
        let next_event = [
            (next_gen < opts.samples).then(|| t0 + next_gen * period_ns),
            queue.peek().map(|Reverse((at, _, _))| *at),
        ]
        .into_iter()
        .flatten()
        .min()
        .unwrap_or(now + 1_000_000);
        let sleep = next_event
            .saturating_sub(monotonic_ns())
            .clamp(20_000, 1_000_000);
        if node.wait(Duration::from_nanos(sleep)).is_err() {
            report.interrupted = true;
            break;
        }
    }
    if let Some(path) = &opts.record {
        write_npy(path, &received)?;
    }
    if let Some(path) = &opts.record_sent {
        write_npy(path, &sent_rows)?;
    }
    Ok(report)
}
