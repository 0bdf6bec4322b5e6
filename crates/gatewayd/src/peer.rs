use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Duration;

use crate::clock::monotonic_ns;
use crate::config::Services;
use tactile_signal::{MAX_CHANNELS, Sample, SampleFlags, Schema, Side};

use crate::interim::Impairment;
use crate::ipc::{IpcError, SampleReceiver, SampleSender, create_node};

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
    /// Which side it plays.
    pub side: Side,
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
    /// Seed of the simulated trace.
    pub trace_seed: u64,
    /// Impairment of the sent stream.
    pub impairment: Impairment,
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

/// SplitMix64: a tiny seeded generator for the interim impairment and trace.
#[derive(Debug, Clone)]
struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// INTERIM simulated trace: smooth motion (sums of sines), its velocity, and
/// a spring-like contact force, within the paper schema's limits.
fn simulated(side: Side, seed: u64, k: u64, period_s: f64, out: &mut [f64; MAX_CHANNELS]) {
    let mut rng = SplitMix(seed ^ (u64::from(side.as_u8()) << 32));
    let t = k as f64 * period_s;
    for axis in 0..3 {
        let (f1, f2) = (0.3 + 0.7 * rng.uniform(), 1.1 + 1.5 * rng.uniform());
        let (ph1, ph2) = (
            std::f64::consts::TAU * rng.uniform(),
            std::f64::consts::TAU * rng.uniform(),
        );
        let w1 = std::f64::consts::TAU * f1;
        let w2 = std::f64::consts::TAU * f2;
        let p = 0.05 * (w1 * t + ph1).sin() + 0.02 * (w2 * t + ph2).sin();
        let v = 0.05 * w1 * (w1 * t + ph1).cos() + 0.02 * w2 * (w2 * t + ph2).cos();
        let f = -200.0 * (p - 0.03).max(0.0) - 2.0 * v;
        out[axis] = p;
        out[3 + axis] = v;
        out[6 + axis] = f;
    }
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
    let schema = Schema::paper_default(opts.side);
    let buffer = opts.services.subscriber_buffer;
    let (node, _, _) = create_node(&opts.node_name)?;
    let tx = SampleSender::open(&node, opts.services.input(opts.side), buffer)?;
    let rx = SampleReceiver::open(&node, opts.services.output(opts.side.opposite()), buffer)?;
    let mut report = PeerReport::default();
    let mut received = Vec::new();
    let mut sent_rows = Vec::new();

    if let Some(limit) = opts.wait_for_peers {
        let start = monotonic_ns();
        let own_out = SampleReceiver::open(&node, opts.services.output(opts.side), buffer)
            .map(|r| r.name().to_owned())?;
        loop {
            let gateway_in = tx.subscribers(&node, buffer) >= 1;
            let gateway_out = rx.publishers(&node, buffer) >= 1;
            // Our own output stream needs the other peer (plus the probe above).
            let other = crate::ipc::sample_service(&node, &own_out, buffer)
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
    let mut rng = SplitMix(opts.impairment.seed ^ 0x5EED);
    let mut in_burst = false;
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
            let imp = &opts.impairment;
            let impaired = if k < imp.clean_start {
                false
            } else {
                if in_burst {
                    in_burst = rng.uniform() >= 1.0 / imp.burst_length;
                } else {
                    in_burst = rng.uniform() < imp.burst_start;
                }
                let bernoulli = rng.uniform() < imp.loss;
                in_burst || bernoulli
            };
            // The handshake samples are not jittered either, so the session
            // starts at the first sequence number.
            let jitter = if k < imp.clean_start {
                0.0
            } else {
                imp.jitter_us * rng.uniform()
            };
            let delay = imp.delay_us + jitter;
            if opts.record_sent.is_some() {
                simulated(
                    opts.side,
                    opts.trace_seed,
                    k,
                    opts.period.as_secs_f64(),
                    &mut values,
                );
                if let Ok(s) =
                    Sample::real(opts.side, opts.start_sequence + k, gen_ns, &values[..n])
                {
                    sent_rows.push(row(&s, gen_ns));
                }
            }
            if impaired {
                report.impaired += 1;
                continue;
            }
            let malformed = k >= imp.clean_start
                && opts
                    .malformed_every
                    .is_some_and(|m| (k + 1).is_multiple_of(m));
            let send_at = gen_ns + (delay * 1e3) as u64;
            queue.push(Reverse((send_at, k, u8::from(malformed))));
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
            simulated(
                opts.side,
                opts.trace_seed,
                k,
                opts.period.as_secs_f64(),
                &mut values,
            );
            let gen_ns = t0 + k * period_ns;
            let Ok(mut sample) =
                Sample::real(opts.side, opts.start_sequence + k, gen_ns, &values[..n])
            else {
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
