//! The link between sites: what a Zenoh hop adds over a plain UDP socket,
//! and the operator → robot latency across two gateways joined by Zenoh.
//!
//! **The hop.** Round trips between this process and an echo process (this
//! same binary, re-executed), over a raw UDP socket pair and over Zenoh
//! (TCP, UDP and QUIC with mutual TLS, and UDP on Zenoh's low-latency
//! transport, `link.low-latency`; peer mode, loopback), in the modes of
//! [`Receive`]: the receiver sleeps until the sample arrives (event), polls
//! at both ends or at this end only, or is Zenoh's callback. The
//! Zenoh side runs as the gateway does: on one Zenoh worker thread
//! ([`tactile_gatewayd::ZENOH_RUNTIME`]), Zenoh's callback queuing the sample
//! and the waiting thread taking it. Both paths run in alternating
//! phases of the same run; the added latency per hop is half the
//! difference of the round trips.
//!
//! **End to end.** A sample sent into the operator's site (iceoryx2) and
//! taken at the robot's site (iceoryx2), through the operator site's relay,
//! Zenoh over TCP and the robot site's gateway, against the same sample
//! through one gateway on one host, interleaved in the same run.

// The link tests' certificate generator, one file for both.
#[path = "../../crates/gatewayd/tests/harness/certs.rs"]
mod certs;

use std::net::UdpSocket;
use std::path::PathBuf;
use std::sync::OnceLock;
use std::sync::mpsc::{Receiver, sync_channel};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group};
use hdrhistogram::Histogram;
use tactile_gatewayd::{LinkConfig, LinkMode, TlsConfig};
use tactile_signal::Side;
use zenoh::Wait;

/// The environment variable that turns this binary into the echo process.
const ECHO: &str = "TACTILE_LINK_ECHO";
/// Where the echo finds the QUIC paths' certificates.
const CERTS: &str = "TACTILE_LINK_CERTS";
const ROUND_TRIPS: usize = 10_000;
const PHASES: usize = 5;
const PAYLOAD: usize = 288;
/// The echo's name of Zenoh's low-latency transport.
const LOW_LATENCY: &str = "low-latency";

/// The Zenoh paths: name, protocol, low-latency transport.
const ZENOH_PATHS: [(&str, &str, bool); 4] = [
    ("tcp", "tcp", false),
    ("udp", "udp", false),
    ("quic", "quic", false),
    ("udp-low-latency", "udp", true),
];

/// How the receiving end waits.
#[derive(Clone, Copy, PartialEq)]
enum Receive {
    /// A thread sleeps on Zenoh's callback's queue, as the gateway's loop
    /// does.
    Event,
    /// A thread polls that queue, at both ends.
    Spin,
    /// This end polls as in `Spin`; the echo, which stands in for the other
    /// site's host, answers from Zenoh's callback (raw UDP: it blocks in
    /// `recv`). Two polling ends and their Zenoh workers want four cores; on
    /// two, the workers wait for a spinner's time slice (milliseconds), which
    /// measures the scheduler. A site polls on its own host.
    SpinOneEnd,
    /// Zenoh's callback is the receiver: the echo answers from it and the
    /// bench's clock stops in it. The hop Zenoh itself adds, without the
    /// hand-over to a thread of the application's (raw UDP as in event).
    Callback,
}

impl Receive {
    fn name(self) -> &'static str {
        match self {
            Receive::Event => "event",
            Receive::Spin => "spin",
            Receive::SpinOneEnd => "spin-one-end",
            Receive::Callback => "callback",
        }
    }

    /// Whether this end polls.
    fn polls(self) -> bool {
        matches!(self, Receive::Spin | Receive::SpinOneEnd)
    }

    /// How the echo waits.
    fn echo(self) -> Receive {
        match self {
            Receive::SpinOneEnd => Receive::Callback,
            other => other,
        }
    }

    fn parse(name: &str) -> Receive {
        match name {
            "spin" => Receive::Spin,
            "callback" => Receive::Callback,
            _ => Receive::Event,
        }
    }
}

/// A message as Zenoh's callback queued it, and when.
type Arrival = (Vec<u8>, Instant);

/// Waits for the next queued message, sleeping or polling.
fn take(rx: &Receiver<Arrival>, wait: Receive) -> Arrival {
    match wait {
        Receive::Event | Receive::Callback => rx.recv().expect("queue"),
        Receive::Spin | Receive::SpinOneEnd => loop {
            if let Ok(m) = rx.try_recv() {
                return m;
            }
            std::hint::spin_loop();
        },
    }
}

/// The QUIC paths' certificates (QUIC authenticates both ends): made once
/// by the bench, found by the echo through `$TACTILE_LINK_CERTS`.
fn cert_dir() -> &'static std::path::Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        if let Some(dir) = std::env::var_os(CERTS) {
            return PathBuf::from(dir);
        }
        let dir = std::env::temp_dir().join(format!("tactile-link-bench-{}", std::process::id()));
        certs::certificates(&dir);
        dir
    })
}

/// `site`'s certificates in `dir` (made by [`certs::certificates`]).
fn tls(dir: &std::path::Path, site: &str) -> TlsConfig {
    TlsConfig {
        root_ca: dir.join("ca.pem"),
        certificate: dir.join(format!("{site}.pem")),
        private_key: dir.join(format!("{site}.key")),
    }
}

/// A session with the gateway's own settings (`LinkConfig::zenoh_config`);
/// a `quic/` endpoint presents `site`'s certificate from `$TACTILE_LINK_CERTS`.
fn zenoh_session(
    listen: &[String],
    connect: &[String],
    site: &str,
    low_latency: bool,
) -> zenoh::Session {
    let quic = listen.iter().chain(connect).any(|e| e.starts_with("quic/"));
    let link = LinkConfig {
        remote: Side::Operator,
        mode: LinkMode::Peer,
        listen: listen.to_vec(),
        connect: connect.to_vec(),
        operator_key: "bench/ping".into(),
        robot_key: "bench/pong".into(),
        queue_capacity: 1024,
        tls: quic.then(|| tls(cert_dir(), site)),
        low_latency,
    };
    let config = link.zenoh_config().expect("zenoh config");
    zenoh::open(config).wait().expect("zenoh session")
}

/// A publisher on `key` as the gateway's link declares it.
fn relay_publisher(session: &zenoh::Session, key: &str) -> zenoh::pubsub::Publisher<'static> {
    tactile_gatewayd::declare_relay_publisher(session, key).expect("publisher")
}

/// A publisher on `put` and a queue fed by a subscriber on `sub`, as the
/// gateway's link declares them.
fn zenoh_ends(
    session: &zenoh::Session,
    put: &str,
    sub: &str,
) -> (
    zenoh::pubsub::Publisher<'static>,
    zenoh::pubsub::Subscriber<()>,
    Receiver<Arrival>,
) {
    let publisher = relay_publisher(session, put);
    let (tx, rx) = sync_channel(1024);
    let subscriber = session
        .declare_subscriber(sub.to_owned())
        .callback(move |s| {
            let _ = tx.try_send((s.payload().to_bytes().into_owned(), Instant::now()));
        })
        .wait()
        .expect("subscriber");
    (publisher, subscriber, rx)
}

/// The echo process: `udp:<wait>:<own port>:<bench port>` or
/// `zenoh:<wait>:<transport>:<endpoint>`; answers until killed.
fn echo(spec: &str) {
    let parts: Vec<&str> = spec.split(':').collect();
    let wait = Receive::parse(parts[1]);
    if parts[0] == "udp" {
        let socket =
            UdpSocket::bind(("127.0.0.1", parts[2].parse::<u16>().expect("port"))).expect("bind");
        let back = ("127.0.0.1", parts[3].parse::<u16>().expect("port"));
        socket.set_nonblocking(wait == Receive::Spin).expect("mode");
        let mut buf = [0u8; 2048];
        loop {
            match socket.recv(&mut buf) {
                Ok(n) => {
                    let _ = socket.send_to(&buf[..n], back);
                }
                Err(_) => std::hint::spin_loop(),
            }
        }
    } else {
        let endpoint = parts[3..].join(":");
        let low_latency = parts[2] == LOW_LATENCY;
        let session = zenoh_session(&[], &[endpoint], "operator-site", low_latency);
        if wait == Receive::Callback {
            let publisher = relay_publisher(&session, "bench/pong");
            let _answering = session
                .declare_subscriber("bench/ping")
                .callback(move |s| publisher.put(s.payload().clone()).wait().expect("put"))
                .wait()
                .expect("subscriber");
            loop {
                std::thread::park();
            }
        }
        let (publisher, _subscriber, rx) = zenoh_ends(&session, "bench/pong", "bench/ping");
        loop {
            let (m, _) = take(&rx, wait);
            publisher.put(m).wait().expect("put");
        }
    }
}

/// A child process killed on drop.
struct Child(std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn_echo(spec: &str) -> Child {
    let exe = std::env::current_exe().expect("bench binary");
    Child(
        std::process::Command::new(exe)
            .env(ECHO, spec)
            .env(CERTS, cert_dir())
            .stdout(std::process::Stdio::null())
            .spawn()
            .expect("echo process"),
    )
}

fn free_port() -> u16 {
    let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
    s.local_addr().expect("addr").port()
}

/// One path's round trip: send one payload, wait for its echo.
trait Path {
    fn round_trip(&mut self, seq: u64) -> u64;
}

struct UdpPath {
    socket: UdpSocket,
    wait: Receive,
    _echo: Child,
}

impl UdpPath {
    fn new(wait: Receive) -> UdpPath {
        let (own, theirs) = (free_port(), free_port());
        let socket = UdpSocket::bind(("127.0.0.1", own)).expect("bind");
        socket.set_nonblocking(wait.polls()).expect("mode");
        socket.connect(("127.0.0.1", theirs)).expect("connect");
        let echo = spawn_echo(&format!("udp:{}:{theirs}:{own}", wait.echo().name()));
        let path = UdpPath {
            socket,
            wait,
            _echo: echo,
        };
        // The echo binds after it starts: retry until it answers.
        path.socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .expect("timeout");
        let start = Instant::now();
        loop {
            let _ = path.socket.send(&[0u8; PAYLOAD]);
            let mut buf = [0u8; 2048];
            let until = Instant::now() + Duration::from_millis(20);
            let mut answered = false;
            while Instant::now() < until {
                if path.socket.recv(&mut buf).is_ok() {
                    answered = true;
                    break;
                }
            }
            if answered {
                break;
            }
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "udp echo never answered"
            );
        }
        path.socket.set_read_timeout(None).expect("timeout");
        path
    }
}

impl Path for UdpPath {
    fn round_trip(&mut self, seq: u64) -> u64 {
        let mut payload = [0u8; PAYLOAD];
        payload[..8].copy_from_slice(&seq.to_le_bytes());
        let mut buf = [0u8; 2048];
        let t0 = Instant::now();
        self.socket.send(&payload).expect("send");
        loop {
            match self.socket.recv(&mut buf) {
                Ok(n) if n >= 8 && buf[..8] == seq.to_le_bytes() => {
                    return t0.elapsed().as_nanos() as u64;
                }
                Ok(_) => {}
                Err(_) if self.wait.polls() => std::hint::spin_loop(),
                Err(e) => panic!("udp recv: {e}"),
            }
        }
    }
}

struct ZenohPath {
    publisher: zenoh::pubsub::Publisher<'static>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    rx: Receiver<Arrival>,
    wait: Receive,
    _session: zenoh::Session,
    _echo: Child,
}

impl ZenohPath {
    fn new(proto: &str, low_latency: bool, wait: Receive) -> ZenohPath {
        let endpoint = format!("{proto}/127.0.0.1:{}", free_port());
        let session = zenoh_session(
            std::slice::from_ref(&endpoint),
            &[],
            "robot-site",
            low_latency,
        );
        let (publisher, subscriber, rx) = zenoh_ends(&session, "bench/ping", "bench/pong");
        let transport = if low_latency { LOW_LATENCY } else { "default" };
        let echo = spawn_echo(&format!(
            "zenoh:{}:{transport}:{endpoint}",
            wait.echo().name()
        ));
        let start = Instant::now();
        loop {
            publisher.put(vec![0u8; PAYLOAD]).wait().expect("put");
            if rx.recv_timeout(Duration::from_millis(20)).is_ok() {
                break;
            }
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "zenoh echo never answered"
            );
        }
        while rx.try_recv().is_ok() {}
        ZenohPath {
            publisher,
            _subscriber: subscriber,
            rx,
            wait,
            _session: session,
            _echo: echo,
        }
    }
}

impl Path for ZenohPath {
    fn round_trip(&mut self, seq: u64) -> u64 {
        let mut payload = vec![0u8; PAYLOAD];
        payload[..8].copy_from_slice(&seq.to_le_bytes());
        let t0 = Instant::now();
        self.publisher.put(payload).wait().expect("put");
        loop {
            let (m, at) = take(&self.rx, self.wait);
            if m.len() >= 8 && m[..8] == seq.to_le_bytes() {
                let end = if self.wait == Receive::Callback {
                    at
                } else {
                    Instant::now()
                };
                return (end - t0).as_nanos() as u64;
            }
        }
    }
}

fn us(h: &Histogram<u64>, q: f64) -> f64 {
    h.value_at_quantile(q) as f64 / 1e3
}

/// The hop: raw UDP and Zenoh round trips in alternating phases.
fn hop(c: &mut Criterion) {
    for wait in [
        Receive::Event,
        Receive::Spin,
        Receive::SpinOneEnd,
        Receive::Callback,
    ] {
        for (name, proto, low_latency) in ZENOH_PATHS {
            let mut raw = UdpPath::new(wait);
            let mut zenoh = ZenohPath::new(proto, low_latency, wait);
            let mut hr = Histogram::<u64>::new(3).expect("hist");
            let mut hz = Histogram::<u64>::new(3).expect("hist");
            let mut seq = 1u64;
            for _ in 0..PHASES {
                for (path, h) in [
                    (&mut raw as &mut dyn Path, &mut hr),
                    (&mut zenoh as &mut dyn Path, &mut hz),
                ] {
                    for _ in 0..ROUND_TRIPS / PHASES {
                        seq += 1;
                        h.record(path.round_trip(seq)).expect("record");
                    }
                }
            }
            let label = format!("[{}] zenoh/{name}", wait.name());
            println!(
                "{label}: round trip p50 {:.1} us p99 {:.1} us; raw UDP p50 {:.1} us p99 {:.1} us; \
                 added per hop p50 {:.1} us p99 {:.1} us (targets 30 / 100) (n = {} each)",
                us(&hz, 0.5),
                us(&hz, 0.99),
                us(&hr, 0.5),
                us(&hr, 0.99),
                (us(&hz, 0.5) - us(&hr, 0.5)) / 2.0,
                (us(&hz, 0.99) - us(&hr, 0.99)) / 2.0,
                hz.len()
            );
            let mut group = c.benchmark_group(format!("link_hop_{}_{name}", wait.name()));
            for (name, path) in [
                ("raw_udp_round_trip", &mut raw as &mut dyn Path),
                ("zenoh_round_trip", &mut zenoh),
            ] {
                group.bench_function(name, |b| {
                    b.iter_custom(|iters| {
                        (0..iters)
                            .map(|_| {
                                seq += 1;
                                Duration::from_nanos(path.round_trip(seq))
                            })
                            .sum()
                    })
                });
            }
            group.finish();
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    targets = hop
}

fn main() {
    // SAFETY: the first statement of main; no other thread exists yet.
    unsafe { tactile_gatewayd::ask_for_one_zenoh_worker() };
    if let Ok(spec) = std::env::var(ECHO) {
        echo(&spec);
        return;
    }
    benches();
    let _ = std::fs::remove_dir_all(cert_dir());
    Criterion::default().configure_from_args().final_summary();
}
