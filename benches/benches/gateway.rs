//! Gateway latency: pass-through versus a plain relay (same wait strategy,
//! same run), the delay from a missed deadline to the published substitute,
//! and the daemon's resident memory.
//!
//! Both paths are two iceoryx2 hops (bench → forwarder → bench); the relay
//! forwards without any logic, so `gateway − relay` is what the gateway's
//! sequence tracking, validation, scoring and recording add. Percentiles
//! come from an hdrhistogram over individual round trips and are printed;
//! criterion reports the mean per round trip.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use criterion::{Criterion, criterion_group};
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use tactile_gatewayd::{
    Config, Control, Gateway, SampleReceiver, SampleSender, Summary, monotonic_ns,
};
use tactile_signal::{Sample, Schema, Side};

/// The bench gateway's config; `predictor(side)` is the body of that
/// side's `[*.predictor]` table and `extra` goes into `[gateway]`.
fn config_with(
    prefix: &str,
    wait: &str,
    predictor: impl Fn(&str) -> String,
    extra: &str,
) -> Config {
    parse(&config_text(prefix, wait, predictor, extra))
}

fn parse(text: &str) -> Config {
    Config::parse(text, std::path::Path::new("bench.toml")).expect("bench config")
}

/// The text behind [`config_with`].
fn config_text(
    prefix: &str,
    wait: &str,
    predictor: impl Fn(&str) -> String,
    extra: &str,
) -> String {
    let (operator_predictor, robot_predictor) = (predictor("operator"), predictor("robot"));
    format!(
        r#"
[gateway]
node-name = "{prefix}-gw"
sample-period-us = 1000
deadline-slack-us = 500
stream-timeout-ms = 5000
wait = "{wait}"
{extra}
[services]
operator-in = "{prefix}/operator/in"
operator-out = "{prefix}/operator/out"
robot-in = "{prefix}/robot/in"
robot-out = "{prefix}/robot/out"
stats = "{prefix}/stats"
[operator.predictor]
{operator_predictor}
[operator.safety]
max-predictions = 2000
recover-samples = 1
variance-limit = 1e9
force-ramp-ms = 100
release-ramp-ms = 1
position-limit = 10.0
velocity-limit = 100.0
force-limit = 20.0
position-step = 20.0
velocity-step = 200.0
force-step = 40.0
[robot.predictor]
{robot_predictor}
[robot.safety]
max-predictions = 2000
recover-samples = 1
variance-limit = 1e9
force-ramp-ms = 100
release-ramp-ms = 1
position-limit = 10.0
velocity-limit = 100.0
force-limit = 20.0
position-step = 20.0
velocity-step = 200.0
force-step = 40.0
[metrics]
stats-interval-ms = 1000
log-interval-s = 3600
"#
    )
}

fn config(prefix: &str, wait: &str) -> Config {
    config_with(prefix, wait, |_| LINEAR.to_owned(), "")
}

/// A side's `[*.predictor]` table body, by side name.
type PredictorTable = dyn Fn(&str) -> String;

const LINEAR: &str = "kind = \"chain\"\nmembers = [{ kind = \"linear\" }]";

/// The shipped ResNet bundle of `side` in front of linear extrapolation, as
/// in edge.toml.
fn bundle_predictor(side: &str) -> String {
    let dir =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../models/{side}-resnet"));
    format!(
        "kind = \"chain\"\nmembers = [{{ kind = \"onnx\", bundle = {:?} }}, {{ kind = \"linear\" }}]",
        dir.display().to_string()
    )
}

/// A forwarder thread: the gateway, or a relay that republishes as is.
struct Forwarder {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<Option<Summary>>>,
}

impl Forwarder {
    fn gateway(config: Config) -> Forwarder {
        let control = Control::new();
        let stop = control.stop_flag();
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            let mut gw = Gateway::start(&config).expect("gateway");
            ready_tx.send(()).expect("ready");
            let reason = gw.run(&control, &mut |_| {}).expect("run");
            Some(gw.finish(reason).expect("finish"))
        });
        ready_rx.recv().expect("gateway started");
        Forwarder {
            stop,
            thread: Some(thread),
        }
    }

    fn relay(prefix: &str, spin: bool) -> Forwarder {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let (flag, prefix) = (stop.clone(), prefix.to_owned());
        let thread = std::thread::spawn(move || {
            let (node, _, _) =
                tactile_gatewayd::create_node(&format!("{prefix}-relay")).expect("node");
            let rx =
                SampleReceiver::open(&node, &format!("{prefix}/relay/in"), 1024, 1).expect("rx");
            let tx =
                SampleSender::open(&node, &format!("{prefix}/relay/out"), 1024, 1).expect("tx");
            let waitset = WaitSetBuilder::new()
                .create::<ipc::Service>()
                .expect("waitset");
            let _guard = waitset.attach_notification(rx.listener()).expect("attach");
            ready_tx.send(()).expect("ready");
            while !flag.load(Ordering::Relaxed) {
                if !spin {
                    let _ = waitset.wait_and_process_once_with_timeout(
                        |_| CallbackProgression::Continue,
                        Duration::from_millis(50),
                    );
                    rx.drain_events();
                }
                while let Some(s) = rx.receive().expect("receive") {
                    tx.send(&s).expect("send");
                }
            }
            None
        });
        ready_rx.recv().expect("relay started");
        Forwarder {
            stop,
            thread: Some(thread),
        }
    }

    fn finish(mut self) -> Option<Summary> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().and_then(|t| t.join().ok()).flatten()
    }
}

struct Client {
    tx: SampleSender,
    rx: SampleReceiver,
    sequence: AtomicU64,
    values: Vec<f64>,
}

impl Client {
    fn new(node: &Node<ipc::Service>, input: &str, output: &str) -> Client {
        Client {
            tx: SampleSender::open(node, input, 1024, 1).expect("tx"),
            rx: SampleReceiver::open(node, output, 1024, 1).expect("rx"),
            sequence: AtomicU64::new(0),
            values: vec![0.01; Schema::paper_default(Side::Operator).len()],
        }
    }

    /// Sends fresh samples until one comes back: a forwarder that has just
    /// started may not be connected yet, and a sample sent before that is
    /// never answered (resending the same sequence would be a duplicate).
    fn connect(&self) {
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        while std::time::Instant::now() < deadline {
            let seq = self.sequence.fetch_add(1, Ordering::Relaxed);
            let sample =
                Sample::real(Side::Operator, seq, monotonic_ns(), &self.values).expect("sample");
            self.tx.send(&sample).expect("send");
            let wait_until = std::time::Instant::now() + Duration::from_millis(5);
            while std::time::Instant::now() < wait_until {
                if let Some(s) = self.rx.receive().expect("receive")
                    && s.sequence == seq
                {
                    return;
                }
                std::hint::spin_loop();
            }
        }
        panic!("the forwarder did not answer within 10 s");
    }

    /// Connects, then runs `WARM_ROUND_TRIPS` unmeasured round trips (the
    /// gateway's session starts with its first sample).
    fn warm(&self) {
        self.connect();
        for _ in 0..WARM_ROUND_TRIPS {
            self.round_trip();
        }
    }

    /// One round trip, ns.
    fn round_trip(&self) -> u64 {
        let seq = self.sequence.fetch_add(1, Ordering::Relaxed);
        let sample =
            Sample::real(Side::Operator, seq, monotonic_ns(), &self.values).expect("sample");
        let t0 = monotonic_ns();
        self.tx.send(&sample).expect("send");
        loop {
            if let Some(s) = self.rx.receive().expect("receive")
                && s.sequence == seq
            {
                return monotonic_ns() - t0;
            }
            std::hint::spin_loop();
        }
    }
}

fn percentiles(label: &str, h: &Histogram<u64>) -> (f64, f64) {
    let (p50, p99) = (
        h.value_at_quantile(0.5) as f64 / 1e3,
        h.value_at_quantile(0.99) as f64 / 1e3,
    );
    println!(
        "{label}: p50 {p50:.2} us  p99 {p99:.2} us  (n = {})",
        h.len()
    );
    (p50, p99)
}

const ROUND_TRIPS: usize = 20_000;
/// Spin mode alternates the two paths in this many phases each.
const SPIN_PHASES: usize = 10;
const WARM_ROUND_TRIPS: usize = 2_000;

/// Starts the forwarder of one path: `true` the gateway, `false` the relay.
fn forwarder(prefix: &str, wait: &str, gateway: bool) -> Forwarder {
    if gateway {
        Forwarder::gateway(config(prefix, wait))
    } else {
        Forwarder::relay(prefix, wait == "spin")
    }
}

fn record_round_trips(client: &Client, h: &mut Histogram<u64>, n: usize) {
    for _ in 0..n {
        h.record(client.round_trip()).expect("record");
    }
}

/// Round trips through the gateway and through the relay, same run.
///
/// Event mode runs both forwarders at once and interleaves single round
/// trips, so that both paths see the same machine noise. Spin mode cannot:
/// two spinning forwarders plus the spinning client are three busy threads
/// on this 2-core VM, and the scheduler's time slices (ms) then swamp both
/// paths (p99 ~8 ms either way when tried). So only one forwarder runs at a
/// time, and the paths alternate in `SPIN_PHASES` phases each, each phase
/// warmed before it is measured.
fn measure_paths(
    prefix: &str,
    wait: &str,
    via_gateway: &Client,
    via_relay: &Client,
) -> (Histogram<u64>, Histogram<u64>) {
    let mut hg = Histogram::<u64>::new(3).expect("hist");
    let mut hr = Histogram::<u64>::new(3).expect("hist");
    if wait == "spin" {
        let per_phase = ROUND_TRIPS / SPIN_PHASES;
        for _ in 0..SPIN_PHASES {
            for (gateway, client, h) in [(true, via_gateway, &mut hg), (false, via_relay, &mut hr)]
            {
                let running = forwarder(prefix, wait, gateway);
                client.warm();
                record_round_trips(client, h, per_phase);
                running.finish();
            }
        }
    } else {
        let (gateway, relay) = (
            forwarder(prefix, wait, true),
            forwarder(prefix, wait, false),
        );
        via_gateway.warm();
        via_relay.warm();
        for _ in 0..ROUND_TRIPS {
            record_round_trips(via_gateway, &mut hg, 1);
            record_round_trips(via_relay, &mut hr, 1);
        }
        relay.finish();
        gateway.finish();
    }
    (hg, hr)
}

fn pass_through(c: &mut Criterion) {
    for wait in ["spin", "event"] {
        let prefix = format!("bench{}-{wait}", std::process::id());
        let (node, _, _) =
            tactile_gatewayd::create_node(&format!("{prefix}-client")).expect("node");
        let via_gateway = Client::new(
            &node,
            &format!("{prefix}/operator/in"),
            &format!("{prefix}/operator/out"),
        );
        let via_relay = Client::new(
            &node,
            &format!("{prefix}/relay/in"),
            &format!("{prefix}/relay/out"),
        );
        let (hg, hr) = measure_paths(&prefix, wait, &via_gateway, &via_relay);
        let (g50, g99) = percentiles(&format!("[{wait}] gateway round trip"), &hg);
        let (r50, r99) = percentiles(&format!("[{wait}] relay round trip  "), &hr);
        println!(
            "[{wait}] added by the gateway: p50 {:.2} us  p99 {:.2} us (targets when spinning: 5 / 20 us)",
            g50 - r50,
            g99 - r99
        );

        // Criterion's means, one forwarder at a time (see `measure_paths`).
        let mut group = c.benchmark_group(format!("gateway_pass_through_{wait}"));
        for (name, gateway, client) in [
            ("gateway", true, &via_gateway),
            ("relay", false, &via_relay),
        ] {
            let running = forwarder(&prefix, wait, gateway);
            client.warm();
            group.bench_function(name, |b| {
                b.iter_custom(|iters| {
                    Duration::from_nanos((0..iters).map(|_| client.round_trip()).sum())
                })
            });
            running.finish();
        }
        group.finish();
        drop((via_gateway, via_relay));
    }
}

/// Operator -> robot across two sites: into the operator site's gateway
/// (iceoryx2), its relay onto Zenoh over TCP on loopback, the robot site's
/// gateway, out to the robot (iceoryx2); against one gateway on one host,
/// single samples interleaved in the same run (event mode: two spinning
/// gateways and a spinning client would be three busy threads on 2 cores).
fn over_link(_c: &mut Criterion) {
    let prefix = format!("bench{}-link", std::process::id());
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("port")
        .port();
    let site = |name: &str, remote: &str, listen: &str, connect: &str| {
        let mut text = config_text(
            &format!("{prefix}-{name}"),
            "event",
            |_| LINEAR.to_owned(),
            "",
        );
        text.push_str(&format!(
            "[link]\nremote = \"{remote}\"\nlisten = [{listen}]\nconnect = [{connect}]\n\
             operator-key = \"{prefix}/operator\"\nrobot-key = \"{prefix}/robot\"\n"
        ));
        parse(&text)
    };
    let endpoint = format!("\"tcp/127.0.0.1:{port}\"");
    let robot_site = Forwarder::gateway(site("rb", "operator", &endpoint, ""));
    let operator_site = Forwarder::gateway(site("op", "robot", "", &endpoint));
    let local = Forwarder::gateway(config(&format!("{prefix}-local"), "event"));
    let (node, _, _) = tactile_gatewayd::create_node(&format!("{prefix}-client")).expect("node");
    let via_link = Client::new(
        &node,
        &format!("{prefix}-op/operator/in"),
        &format!("{prefix}-rb/operator/out"),
    );
    let via_local = Client::new(
        &node,
        &format!("{prefix}-local/operator/in"),
        &format!("{prefix}-local/operator/out"),
    );
    via_link.warm();
    via_local.warm();
    let mut hl = Histogram::<u64>::new(3).expect("hist");
    let mut hg = Histogram::<u64>::new(3).expect("hist");
    for _ in 0..ROUND_TRIPS / 2 {
        record_round_trips(&via_link, &mut hl, 1);
        record_round_trips(&via_local, &mut hg, 1);
    }
    let (l50, l99) = percentiles(
        "[event] operator -> robot over the link (two gateways, Zenoh/TCP)",
        &hl,
    );
    let (g50, g99) = percentiles(
        "[event] operator -> robot on one host (one gateway)          ",
        &hg,
    );
    println!(
        "[event] the link adds: p50 {:.2} us  p99 {:.2} us",
        l50 - g50,
        l99 - g99
    );
    for f in [local, operator_site, robot_site] {
        f.finish();
    }
}

/// Sends at the real 1 kHz rate, leaving out every fifth sample, and reads
/// the gateway's own deadline-to-publication histogram.
fn missed_deadline(_c: &mut Criterion) {
    let have_bundles = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models/operator-resnet/bundle.json")
        .is_file();
    if !have_bundles {
        eprintln!("skipping the ResNet cases: models/operator-resnet is missing");
    }
    let linear = |_: &str| LINEAR.to_owned();
    let mut cases: Vec<(&str, &str, bool, &PredictorTable)> = vec![
        ("spin, linear", "spin", false, &linear),
        ("event, linear", "event", false, &linear),
    ];
    if have_bundles {
        cases.push((
            "spin, resnet at the deadline",
            "spin",
            false,
            &bundle_predictor,
        ));
        cases.push((
            "spin, resnet predict-ahead",
            "spin",
            true,
            &bundle_predictor,
        ));
    }
    for (label, wait, ahead, predictor) in cases {
        let prefix = format!(
            "bench{}-miss-{}",
            std::process::id(),
            label.replace([' ', ','], "")
        );
        let (node, _, _) =
            tactile_gatewayd::create_node(&format!("{prefix}-client")).expect("node");
        let config = config_with(
            &prefix,
            wait,
            predictor,
            &format!("predict-ahead = {ahead}"),
        );
        let gateway = Forwarder::gateway(config);
        let client = Client::new(
            &node,
            &format!("{prefix}/operator/in"),
            &format!("{prefix}/operator/out"),
        );
        // A realistic stream (the networks were trained on the simulator):
        // the simulated operator of the tapping task.
        let sim = tactile_sim::simulate(
            tactile_sim::Task::TappingMaxStiffnessZ,
            &tactile_sim::SimConfig::default(),
            5.5,
            0,
        )
        .expect("simulation");
        let t0 = monotonic_ns() + 1_000_000;
        for k in 0..5000u64 {
            // Sleep through most of the period and spin only its last 200 us:
            // a client spinning the whole period would be a second busy
            // thread beside the spinning gateway on this 2-core VM, leaving
            // no core for anything else, and the preemptions that follow
            // land in the figures as multi-millisecond delays.
            let due = t0 + k * 1_000_000;
            let now = monotonic_ns();
            if due > now + 200_000 {
                std::thread::sleep(Duration::from_nanos(due - now - 200_000));
            }
            while monotonic_ns() < due {
                while client.rx.receive().expect("receive").is_some() {}
                std::hint::spin_loop();
            }
            while client.rx.receive().expect("receive").is_some() {}
            if k % 5 != 4 {
                let row = sim.operator_row(k as usize);
                let s = Sample::real(Side::Operator, k, monotonic_ns(), row).expect("sample");
                client.tx.send(&s).expect("send");
            }
        }
        let summary = gateway.finish().expect("summary");
        let d = &summary.stats.directions[0];
        println!(
            "[{label}] missed deadline -> substitute published: p50 {:.2} us  p99 {:.2} us  max {:.2} us over {} substitutes, last by {} ({} predictor errors) (target p99 <= 50 us)",
            d.substitution_delay_p50_ns as f64 / 1e3,
            d.substitution_delay_p99_ns as f64 / 1e3,
            d.substitution_delay_max_ns as f64 / 1e3,
            d.counters.substituted,
            d.predictor,
            d.counters.predictor_errors
        );
    }
}

/// Resident memory of a `gatewayd` process (the release binary next to this
/// bench's directory), from /proc after it has run for a second.
fn resident_memory(_c: &mut Criterion) {
    let Ok(exe) = std::env::current_exe() else {
        return;
    };
    let Some(bin) = exe
        .parent()
        .and_then(|d| d.parent())
        .map(|d| d.join("gatewayd"))
    else {
        return;
    };
    if !bin.is_file() {
        println!(
            "gatewayd RSS: skipped, {} not built (cargo build --release -p tactile-gatewayd)",
            bin.display()
        );
        return;
    }
    let edge = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../edge.toml");
    let dir = std::env::temp_dir().join(format!("gatewayd-rss-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let text = std::fs::read_to_string(&edge)
        .expect("edge.toml")
        .replace("tactile/", &format!("rss{}/", std::process::id()))
        .replace("enabled = true", "enabled = false")
        .replace(
            "\"models/",
            &format!("\"{}/../models/", env!("CARGO_MANIFEST_DIR")),
        );
    let cfg = dir.join("edge.toml");
    std::fs::write(&cfg, text).expect("config");
    let mut child = std::process::Command::new(&bin)
        .arg("--config")
        .arg(&cfg)
        .spawn()
        .expect("gatewayd");
    std::thread::sleep(Duration::from_secs(2));
    let status =
        std::fs::read_to_string(format!("/proc/{}/status", child.id())).unwrap_or_default();
    for line in status.lines().filter(|l| {
        l.starts_with("VmRSS")
            || l.starts_with("RssAnon")
            || l.starts_with("RssFile")
            || l.starts_with("RssShmem")
    }) {
        println!("gatewayd {line} (target VmRSS <= 50 MB)");
    }
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let _ = child.wait();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    targets = pass_through, over_link, missed_deadline, resident_memory
}

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
