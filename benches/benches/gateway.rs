//! Gateway latency: pass-through versus a plain relay (same wait strategy,
//! same run), the delay from a missed deadline to the published substitute,
//! and the daemon's resident memory.
//!
//! Both paths are two iceoryx2 hops (bench → forwarder → bench); the relay
//! forwards without any logic, so `gateway − relay` is what the gateway's
//! sequence tracking, validation, scoring and recording add. Percentiles
//! come from an hdrhistogram over individual round trips and are printed;
//! criterion reports the mean per round trip.

mod support;

use std::time::Duration;

use criterion::Criterion;
use hdrhistogram::Histogram;
use support::*;
use tactile_gatewayd::monotonic_ns;
use tactile_signal::{Sample, Side};

/// Spin mode alternates the two paths in this many phases each.
const SPIN_PHASES: usize = 10;

/// Starts the forwarder of one path: `true` the gateway, `false` the relay.
fn forwarder(prefix: &str, wait: &str, gateway: bool) -> Forwarder {
    if gateway {
        Forwarder::gateway(config(prefix, wait))
    } else {
        Forwarder::relay(prefix, wait == "spin")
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
/// (iceoryx2), its relay onto Zenoh on loopback (TCP, and UDP on Zenoh's
/// low-latency transport), the robot site's gateway, out to the robot
/// (iceoryx2); against one gateway on one host, single samples interleaved
/// in the same run (event mode: two spinning gateways and a spinning client
/// would be three busy threads on 2 cores).
fn over_link(_c: &mut Criterion) {
    let prefix = format!("bench{}-link", std::process::id());
    let (node, _, _) = tactile_gatewayd::create_node(&format!("{prefix}-client")).expect("node");
    // The two sites' gateways of one link, and the client through them.
    let pair = |tag: &str, endpoint: &str, low_latency: bool| {
        let site = |name: &str, remote: &str, listen: &str, connect: &str| {
            let mut text = config_text(&format!("{prefix}-{tag}{name}"), "event", linear, "");
            text.push_str(&format!(
                "[link]\nremote = \"{remote}\"\nlisten = [{listen}]\nconnect = [{connect}]\n\
                 operator-key = \"{prefix}/{tag}/operator\"\nrobot-key = \"{prefix}/{tag}/robot\"\n\
                 low-latency = {low_latency}\n"
            ));
            parse(&text)
        };
        let endpoint = format!("\"{endpoint}\"");
        let sites = [
            Forwarder::gateway(site("rb", "operator", &endpoint, "")),
            Forwarder::gateway(site("op", "robot", "", &endpoint)),
        ];
        let client = Client::new(
            &node,
            &format!("{prefix}-{tag}op/operator/in"),
            &format!("{prefix}-{tag}rb/operator/out"),
        );
        client.warm();
        (sites, client)
    };
    let port = |proto: &str| {
        if proto == "udp" {
            std::net::UdpSocket::bind("127.0.0.1:0").and_then(|s| s.local_addr())
        } else {
            std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr())
        }
        .expect("port")
        .port()
    };
    let (tcp_sites, via_tcp) = pair("tcp", &format!("tcp/127.0.0.1:{}", port("tcp")), false);
    let (udp_sites, via_udp) = pair("udp", &format!("udp/127.0.0.1:{}", port("udp")), true);
    let local = Forwarder::gateway(config(&format!("{prefix}-local"), "event"));
    let via_local = Client::new(
        &node,
        &format!("{prefix}-local/operator/in"),
        &format!("{prefix}-local/operator/out"),
    );
    via_local.warm();
    let mut ht = Histogram::<u64>::new(3).expect("hist");
    let mut hu = Histogram::<u64>::new(3).expect("hist");
    let mut hg = Histogram::<u64>::new(3).expect("hist");
    for _ in 0..ROUND_TRIPS / 2 {
        record_round_trips(&via_tcp, &mut ht, 1);
        record_round_trips(&via_udp, &mut hu, 1);
        record_round_trips(&via_local, &mut hg, 1);
    }
    let (g50, g99) = percentiles(
        "[event] operator -> robot on one host (one gateway)                             ",
        &hg,
    );
    for (label, h) in [
        ("Zenoh/TCP", &ht),
        ("Zenoh/UDP, low-latency transport", &hu),
    ] {
        let (l50, l99) = percentiles(
            &format!("[event] operator -> robot over the link (two gateways, {label:<33})"),
            h,
        );
        println!(
            "[event] the link ({label}) adds: p50 {:.2} us  p99 {:.2} us",
            l50 - g50,
            l99 - g99
        );
    }
    for f in [local].into_iter().chain(tcp_sites).chain(udp_sites) {
        f.finish();
    }
}

/// One case of [`missed_deadline`]: the wait strategy, what goes into
/// `[gateway]`, and whether the sides predict with the shipped ResNet.
struct MissCase {
    label: &'static str,
    wait: &'static str,
    gateway: &'static str,
    /// The body of each side's `[*.predictor]` table.
    predictor: fn(&str) -> String,
}

/// Issue 12's online selection: the ResNet, linear extrapolation and the
/// hold all predict every miss, and each channel publishes the member with
/// the lowest recent error against the late truths.
fn lowest_error(side: &str) -> String {
    format!(
        "kind = \"chain\"\nmembers = [{}, {{ kind = \"linear\" }}, {{ kind = \"zoh\" }}]\n\
         select = \"lowest-error\"",
        resnet_member(side)
    )
}

/// Both sides at the real 1 kHz rate, the operator leaving out every fifth
/// sample: the gateway's own deadline-to-publication histogram of the
/// operator's substitutes, and the robot's one-way latency through the
/// gateway when its sample lands on the operator's deadline (sent half a
/// period after the operator's, which is the deadline slack): there, a
/// network run at the deadline on the forwarding thread delays it.
fn missed_deadline(_c: &mut Criterion) {
    let have_bundles = ["operator", "robot"].iter().all(|side| {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../models/{side}-resnet/bundle.json"))
            .is_file()
    });
    if !have_bundles {
        eprintln!("skipping the ResNet cases: models/<side>-resnet is missing");
    }
    let case = |label, wait, gateway, predictor| MissCase {
        label,
        wait,
        gateway,
        predictor,
    };
    let mut cases = vec![
        case("spin, linear", "spin", "", linear),
        case("event, linear", "event", "", linear),
    ];
    if have_bundles {
        for (wait, variants) in [
            (
                "spin",
                [
                    "spin, resnet at the deadline",
                    "spin, resnet predict-ahead",
                    "spin, resnet predictor-thread",
                ],
            ),
            (
                "event",
                [
                    "event, resnet at the deadline",
                    "event, resnet predict-ahead",
                    "event, resnet predictor-thread",
                ],
            ),
        ] {
            cases.push(case(variants[0], wait, "", bundle_predictor));
            cases.push(case(
                variants[1],
                wait,
                "predict-ahead = true",
                bundle_predictor,
            ));
            cases.push(case(
                variants[2],
                wait,
                "predictor-thread = true",
                bundle_predictor,
            ));
        }
        for (label, wait, gateway) in [
            ("spin, lowest-error at the deadline", "spin", ""),
            (
                "spin, lowest-error predictor-thread",
                "spin",
                "predictor-thread = true",
            ),
            ("event, lowest-error at the deadline", "event", ""),
            (
                "event, lowest-error predictor-thread",
                "event",
                "predictor-thread = true",
            ),
        ] {
            cases.push(case(label, wait, gateway, lowest_error));
        }
    }
    // The gateway's forwarding thread on CPU 1, everything else (this
    // client, the predictor threads) on CPU 0, as `[gateway]`'s CPU
    // settings are meant to be used. Unpinned, a client that busy-waits
    // for the robot's output shares a core with the gateway it just woke
    // (the scheduler places a woken thread near its waker), and the
    // figures measure that queue instead (hundreds of us, in event mode).
    let pinned = std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2)
        && tactile_benches::pin_current_thread_to(0);
    if !pinned {
        eprintln!("one CPU: the gateway and this client share it");
    }
    // `TACTILE_MISS_CASES=event` runs the cases whose label holds `event`.
    let only = std::env::var("TACTILE_MISS_CASES").unwrap_or_default();
    for c in cases.iter().filter(|c| c.label.contains(&only)) {
        run_misses(c, pinned);
    }
}

fn run_misses(c: &MissCase, pinned: bool) {
    let label = c.label;
    let cpus = if pinned {
        "forwarding-cpus = [1]\nworker-cpus = [0]\n"
    } else {
        ""
    };
    let prefix = format!(
        "bench{}-miss-{}",
        std::process::id(),
        label.replace([' ', ','], "")
    );
    let (node, _, _) = tactile_gatewayd::create_node(&format!("{prefix}-client")).expect("node");
    let predictor = c.predictor;
    let extra = format!("{cpus}{}", c.gateway);
    let gateway = Forwarder::gateway(config_with(&prefix, c.wait, predictor, &extra));
    let side = |name: &str| {
        Client::new(
            &node,
            &format!("{prefix}/{name}/in"),
            &format!("{prefix}/{name}/out"),
        )
    };
    let (operator, robot) = (side("operator"), side("robot"));
    // A realistic stream (the networks were trained on the simulator):
    // the simulated operator of the tapping task.
    let sim = tactile_sim::simulate(
        tactile_sim::Task::TappingMaxStiffnessZ,
        &tactile_sim::SimConfig::default(),
        5.5,
        0,
    )
    .expect("simulation");
    let mut on_deadline = Histogram::<u64>::new(3).expect("hist");
    let mut elsewhere = Histogram::<u64>::new(3).expect("hist");
    let mut unanswered = 0u64;
    let t0 = monotonic_ns() + 1_000_000;
    for k in 0..5000u64 {
        let due = t0 + k * 1_000_000;
        sleep_then_spin(due, &[&operator, &robot]);
        if k % 5 != 4 {
            let row = sim.operator_row(k as usize);
            let s = Sample::real(Side::Operator, k, monotonic_ns(), row).expect("sample");
            operator.tx.send(&s).expect("send");
        }
        // The robot's sample k, on the deadline of the operator's sample k
        // (the operator's values: the simulated robot's tapping forces
        // leave this bench's envelope).
        sleep_then_spin(due + 500_000, &[&operator]);
        let row = sim.operator_row(k as usize);
        let sent = monotonic_ns();
        robot
            .tx
            .send(&Sample::real(Side::Robot, k, sent, row).expect("sample"))
            .expect("send");
        let latency = loop {
            match robot.rx.receive().expect("receive") {
                Some(s) if s.sequence == k => break Some(monotonic_ns() - sent),
                Some(_) => {}
                // Back to the operator's next sample in time.
                None if monotonic_ns() - sent > 300_000 => break None,
                None => std::hint::spin_loop(),
            }
        };
        // The first 100 periods warm the sessions up.
        match latency {
            _ if k < 100 => {}
            Some(ns) if k % 5 == 4 => on_deadline.record(ns).expect("record"),
            Some(ns) => elsewhere.record(ns).expect("record"),
            None => unanswered += 1,
        }
    }
    let summary = gateway.finish().expect("summary");
    let d = &summary.stats.directions[0];
    println!(
        "[{label}] missed deadline -> substitute published: p50 {:.2} us  p99 {:.2} us  max {:.2} us over {} substitutes, last by {} ({} predictor errors, {} late) (target p99 <= 50 us event, <= 20 us spin)",
        d.substitution_delay_p50_ns as f64 / 1e3,
        d.substitution_delay_p99_ns as f64 / 1e3,
        d.substitution_delay_max_ns as f64 / 1e3,
        d.counters.substituted,
        d.predictor,
        d.counters.predictor_errors,
        d.counters.predictor_late,
    );
    percentiles(
        &format!("[{label}] robot sample on the operator's missed deadline, one way"),
        &on_deadline,
    );
    percentiles(
        &format!("[{label}] robot sample elsewhere, one way"),
        &elsewhere,
    );
    if unanswered > 0 {
        println!("[{label}] {unanswered} robot samples not back within 300 us");
    }
}

/// Sleeps through most of the time to `due` and spins only its last 200 us,
/// draining `clients`' outputs: a client spinning the whole period would be
/// a second busy thread beside a spinning gateway on this 2-core VM, leaving
/// no core for anything else, and the preemptions that follow land in the
/// figures as multi-millisecond delays.
fn sleep_then_spin(due: u64, clients: &[&Client]) {
    let now = monotonic_ns();
    if due > now + 200_000 {
        std::thread::sleep(Duration::from_nanos(due - now - 200_000));
    }
    let drain = || {
        for c in clients {
            while c.rx.receive().expect("receive").is_some() {}
        }
    };
    while monotonic_ns() < due {
        drain();
        std::hint::spin_loop();
    }
    drain();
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

/// One of this bench's targets.
type Target = fn(&mut Criterion);

fn main() {
    // The gateway's own Zenoh runtime (gatewayd's main asks for it the same
    // way). SAFETY: the first statement of main; no other thread exists yet.
    unsafe { tactile_gatewayd::ask_for_one_zenoh_worker() };
    // `cargo bench --bench gateway -- missed` runs the targets whose name
    // holds `missed` (criterion's own filter sees only the criterion
    // benchmarks, and most targets here print their figures instead).
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let targets: [(&str, Target); 4] = [
        ("pass_through", pass_through),
        ("over_link", over_link),
        ("missed_deadline", missed_deadline),
        ("resident_memory", resident_memory),
    ];
    let mut c = Criterion::default()
        .sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1))
        .configure_from_args();
    for (name, target) in targets {
        if filter.as_deref().is_none_or(|f| name.contains(f)) {
            target(&mut c);
        }
    }
    c.final_summary();
}
