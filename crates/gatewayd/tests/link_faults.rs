//! The link between sites under faults: hostile payloads and a flood on the
//! key expression, the link cut (a blackhole: the lease expires) and
//! restored, the other site's gateway killed and restarted (over TCP, and
//! over UDP on the low-latency transport), and the sites disagreeing on
//! `link.low-latency`. Each time
//! the robot receives only finite values inside the envelope, every
//! delivered sequence once, and the stream resumes without a restart.

mod harness;

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use harness::sites::{free_port, recorded, site_configs, site_stats, spawn_peer};
use harness::stream::check_ordered;
use harness::{Proc, REAL, Row, Scene, read_rows};
use tactile_signal::{SAMPLE_TYPE_NAME, Sample, Side};
use zenoh::Wait;

/// `SampleFlags::HELD`: the safety hold's output (the stream lost).
const HELD: u32 = 4;
/// The harness config's force limit and the paper schema's force channels.
const FORCE_LIMIT: f64 = 20.0;

/// The Zenoh session ids the test's publishers attach (a gateway attaches its own).
const ATTACKER: &str = "a1";
const IMPOSTOR: &str = "b2";

/// Every row finite and inside the force envelope, sequences increasing.
fn check_safe_and_ordered(what: &str, rows: &[Row]) {
    check_ordered(what, rows);
    for r in rows {
        assert!(r.values[..9].iter().all(|v| v.is_finite()), "{what}: {r:?}");
        assert!(
            r.values[6..9].iter().all(|f| f.abs() <= FORCE_LIMIT),
            "{what}: force outside the envelope {r:?}"
        );
    }
}

/// A clean stream of `samples` from the side's peer (no impairment).
fn clean_args(samples: u64, wait: bool) -> Vec<String> {
    let mut args = vec![
        "--samples".to_owned(),
        samples.to_string(),
        "--linger-ms".into(),
        "800".into(),
    ];
    if wait {
        args.extend(["--wait-for-peers-s".into(), "60".into()]);
    }
    args
}

#[test]
fn hostile_payloads_and_a_flood_on_the_key_are_counted_and_never_reach_the_robot() {
    let scene = Scene::new("link-hostile");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port("tcp"));
    let [robot_site, _] =
        site_configs(&scene, "event", &endpoint, &endpoint, "queue-capacity = 64");
    let mut gw = scene.gateway_named(&robot_site, "gatewayd-robot-site");
    // The robot's peer alone (the operator's site is this test): it sends
    // for 6 s and records what the gateway gives it of the operator.
    let args = recorded(&scene, "robot", clean_args(6000, false));
    let mut robot = spawn_peer(&scene, &robot_site, "robot", &args);

    let mut config = zenoh::Config::default();
    config.insert_json5("mode", r#""peer""#).expect("mode");
    config
        .insert_json5("listen/endpoints", "[]")
        .expect("listen");
    config
        .insert_json5("connect/endpoints", &format!(r#"["{endpoint}"]"#))
        .expect("connect");
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .expect("scouting");
    let session = zenoh::open(config).wait().expect("zenoh session");
    let key = format!("{}/operator", scene.name);
    let encoding = zenoh::bytes::Encoding::APPLICATION_OCTET_STREAM.with_schema(SAMPLE_TYPE_NAME);
    let attacker = session
        .declare_publisher(key.clone())
        .encoding(encoding.clone())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .expect("publisher");
    let start = Instant::now();
    while !attacker
        .matching_status()
        .wait()
        .expect("matching")
        .matching()
    {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the gateway never subscribed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Transport announcements, hostile and many: keys the gateway cannot
    // read, and a flood of sessions on another transport than its own, none
    // of them the attacker's (whose samples stay judged by their content).
    let prefix = format!("{key}/transport");
    let mut announced = Vec::new();
    let odd = [
        "",
        "/standard",
        "/low-latency/NOT-HEX",
        "/x/1f/0a",
        "/standard/a1",
    ];
    let flood = (0..64).map(|i| format!("/low-latency/c{i:x}"));
    for suffix in odd.into_iter().map(str::to_owned).chain(flood) {
        let token = session
            .liveliness()
            .declare_token(format!("{prefix}{suffix}"))
            .wait()
            .expect("token");
        announced.push(token);
    }
    gw.wait_for_log(&scene, "sessions are refused already");
    // A sample as the gateway relays one: its session's id attached.
    let attack = |s: &Sample| {
        attacker
            .put(s.to_le_bytes().to_vec())
            .attachment(ATTACKER)
            .wait()
            .expect("put")
    };
    // Wrong lengths under the right encoding; the right length under another.
    for len in [0usize, 1, 287, 289, 4096] {
        for _ in 0..20 {
            attacker
                .put(vec![0xA5u8; len])
                .attachment(ATTACKER)
                .wait()
                .expect("put");
        }
    }
    let other = session
        .declare_publisher(key.clone())
        .encoding(zenoh::bytes::Encoding::TEXT_PLAIN)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .expect("publisher");
    let valid = Sample::real(Side::Operator, 0, 0, &[0.1; 9]).expect("sample");
    for _ in 0..100 {
        other
            .put(valid.to_le_bytes().to_vec())
            .attachment(ATTACKER)
            .wait()
            .expect("put");
    }
    // The right length and encoding without the sender's session id, or
    // with one that is not a Zenoh id.
    let long = "a".repeat(33);
    let no_id = [None, Some(""), Some("NOT-HEX"), Some(long.as_str())];
    for id in no_id {
        for _ in 0..10 {
            let put = attacker.put(valid.to_le_bytes().to_vec());
            match id {
                Some(id) => put.attachment(id.as_bytes().to_vec()),
                None => put,
            }
            .wait()
            .expect("put");
        }
    }
    // Valid length and encoding, hostile content: the direction's own
    // validation rejects each (NaN, infinity, beyond the envelope, the
    // wrong side, a sequence past the largest, an unknown version).
    let mut hostile = Vec::new();
    for (i, bad) in [f64::NAN, f64::INFINITY, 1e300].into_iter().enumerate() {
        let mut v = [0.1; 9];
        v[6 + i] = bad;
        let mut s = valid;
        s.values[..9].copy_from_slice(&v);
        hostile.push(s);
    }
    let mut wrong_side = valid;
    wrong_side.side = 2;
    let mut beyond = valid;
    beyond.sequence = u64::MAX;
    let mut version = valid;
    version.version = 9;
    hostile.extend([wrong_side, beyond, version]);
    for s in &hostile {
        for _ in 0..10 {
            attack(s);
        }
    }
    // A second publisher on the key, interleaving with the first: each
    // switch is counted (the samples themselves are duplicates of sample 0).
    std::thread::sleep(Duration::from_millis(200));
    for i in 0..20 {
        let id = if i % 2 == 0 { IMPOSTOR } else { ATTACKER };
        attacker
            .put(valid.to_le_bytes().to_vec())
            .attachment(id)
            .wait()
            .expect("put");
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(200));
    // A flood: 30,000 valid samples as fast as the link takes them.
    let flood = 30_000u64;
    for seq in 1..=flood {
        let s = Sample::real(Side::Operator, seq, seq * 1_000_000, &[0.1; 9]).expect("sample");
        attack(&s);
    }
    robot.wait_success(&scene);
    drop((attacker, other, announced));
    session.close().wait().expect("close");
    gw.signal(libc::SIGTERM);
    gw.wait_success(&scene);

    let stats = site_stats(&scene, "robot-site");
    let link = stats.gateway.link;
    assert_eq!(link.rejected, 240, "{link:?}");
    assert_eq!(link.mismatched, 0, "{link:?}");
    assert!(
        gw.log_text()
            .contains("link.low-latency differs between the sites")
    );
    assert!(
        link.dropped > 0,
        "a flood of {flood} into a queue of 64: {link:?}"
    );
    assert_eq!(link.received + link.dropped, flood + 80, "{link:?}");
    // Twenty switches between the two, unless the queue dropped some of them.
    let changes = stats.gateway.publisher_changes[0];
    assert!((10..=20).contains(&changes), "{changes} publisher changes");
    let operator = &stats.directions[0].counters;
    assert!(operator.malformed_total() >= 50, "{operator:?}");
    let rows = read_rows(&scene.dir.join("robot_rx.npy"));
    check_safe_and_ordered("robot", &rows);
    assert!(
        rows.iter().any(|r| r.flags & REAL != 0),
        "nothing of the flood forwarded"
    );
}

/// A TCP forwarder in front of the robot's site that can turn into a
/// blackhole: bytes are read and dropped both ways, connections stay open,
/// so only the Zenoh lease notices. New connections are accepted and closed
/// while cut.
struct Blackhole {
    port: u16,
    cut: Arc<AtomicBool>,
}

impl Blackhole {
    fn new(target: u16) -> Blackhole {
        let listener = TcpListener::bind("127.0.0.1:0").expect("proxy bind");
        let port = listener.local_addr().expect("addr").port();
        let cut = Arc::new(AtomicBool::new(false));
        let flag = cut.clone();
        std::thread::spawn(move || {
            for client in listener.incoming().flatten() {
                if flag.load(Ordering::Relaxed) {
                    continue;
                }
                let Ok(server) = TcpStream::connect(("127.0.0.1", target)) else {
                    continue;
                };
                let _ = (client.set_nodelay(true), server.set_nodelay(true));
                for (mut from, mut to) in [
                    (
                        client.try_clone().expect("clone"),
                        server.try_clone().expect("clone"),
                    ),
                    (server, client),
                ] {
                    let flag = flag.clone();
                    std::thread::spawn(move || {
                        let mut buf = [0u8; 16384];
                        while let Ok(n @ 1..) = from.read(&mut buf) {
                            if !flag.load(Ordering::Relaxed) && to.write_all(&buf[..n]).is_err() {
                                break;
                            }
                        }
                        let _ = to.shutdown(std::net::Shutdown::Both);
                    });
                }
            }
        });
        Blackhole { port, cut }
    }

    fn set_cut(&self, cut: bool) {
        self.cut.store(cut, Ordering::Relaxed);
    }
}

/// Both sites' gateways (the robot's first) and their peers (the robot,
/// the operator), each peer sending [`SAMPLES`] once it sees the other.
fn start_sites(scene: &Scene, configs: &[PathBuf; 2]) -> ([Proc; 2], [Proc; 2]) {
    let gateways = [
        scene.gateway_named(&configs[0], "gatewayd-robot-site"),
        scene.gateway_named(&configs[1], "gatewayd-operator-site"),
    ];
    let peers = [(0, "robot"), (1, "operator")].map(|(site, side)| {
        let args = recorded(scene, side, clean_args(SAMPLES, true));
        spawn_peer(scene, &configs[site], side, &args)
    });
    (gateways, peers)
}

/// The two sites through the blackhole, each peer sending 12 s: `fault`
/// strikes 2 s in, given both gateways and their configs (robot's site
/// first). Returns what each peer received and the robot site's last stats.
fn cut_and_restore(
    name: &str,
    fault: impl FnOnce(&Scene, &Blackhole, &mut [Proc; 2], &[PathBuf; 2]),
) -> (Vec<Row>, Vec<Row>, tactile_gatewayd::StatsSnapshot) {
    let scene = Scene::new(name);
    let listen_port = free_port("tcp");
    let hole = Blackhole::new(listen_port);
    let configs = site_configs(
        &scene,
        "event",
        &format!("tcp/127.0.0.1:{listen_port}"),
        &format!("tcp/127.0.0.1:{}", hole.port),
        "",
    );
    let (mut gateways, [mut robot, mut operator]) = start_sites(&scene, &configs);
    // Both peers are sending once the robot's gateway logs the stream.
    gateways[0].wait_for_log(&scene, "stream started");
    std::thread::sleep(Duration::from_millis(2000));
    fault(&scene, &hole, &mut gateways, &configs);
    let [g0, g1] = &mut gateways;
    scene.finish(&mut [&mut robot, &mut operator], &mut [g0, g1]);
    (
        read_rows(&scene.dir.join("robot_rx.npy")),
        read_rows(&scene.dir.join("operator_rx.npy")),
        site_stats(&scene, "robot-site"),
    )
}

/// Samples each peer sends in the fault scenes (12 s).
const SAMPLES: u64 = 12_000;

/// The stream was held (the safe state) at the fault, and real samples came
/// back after it, well before the end.
fn check_held_then_resumed(what: &str, rows: &[Row]) {
    check_safe_and_ordered(what, rows);
    let held = rows
        .iter()
        .position(|r| r.flags & HELD != 0)
        .unwrap_or_else(|| panic!("{what}: never held"));
    let resumed = rows[held..]
        .iter()
        .find(|r| r.flags & REAL != 0 && r.flags & HELD == 0)
        .unwrap_or_else(|| panic!("{what}: no real sample after the hold"));
    assert!(
        resumed.sequence < SAMPLES - 2000,
        "{what}: resumed only at {} of {SAMPLES}",
        resumed.sequence
    );
    let after = rows
        .iter()
        .filter(|r| r.sequence > resumed.sequence && r.flags & REAL != 0)
        .count();
    assert!(after > 1000, "{what}: {after} real samples after resuming");
}

/// For the peer of a killed gateway: nothing while it was down (no
/// gateway, no output), then real samples from the restarted one.
fn check_gap_then_resumed(what: &str, rows: &[Row]) {
    check_safe_and_ordered(what, rows);
    let (at, gap) = rows
        .windows(2)
        .enumerate()
        .map(|(i, w)| (i + 1, w[1].sequence - w[0].sequence))
        .max_by_key(|&(_, gap)| gap)
        .unwrap_or_else(|| panic!("{what}: nothing received"));
    assert!(
        gap >= 500,
        "{what}: no outage in the stream (largest gap {gap})"
    );
    let after = rows[at..].iter().filter(|r| r.flags & REAL != 0).count();
    assert!(
        after > 1000,
        "{what}: {after} real samples after the restart"
    );
}

/// The robot's site held the operator's stream through the fault.
fn check_robot_site_held(stats: &tactile_gatewayd::StatsSnapshot) {
    let operator = &stats.directions[0];
    assert!(operator.counters.held > 0, "{operator:?}");
}

#[test]
fn a_cut_link_holds_the_stream_and_it_resumes_when_the_link_returns() {
    let (robot_rx, operator_rx, stats) = cut_and_restore("link-cut", |_, hole, _, _| {
        // Longer than the 3 s lease: both sessions drop the link, then
        // reconnect through the proxy once it forwards again.
        hole.set_cut(true);
        std::thread::sleep(Duration::from_millis(4500));
        hole.set_cut(false);
    });
    check_held_then_resumed("robot", &robot_rx);
    check_held_then_resumed("operator", &operator_rx);
    check_robot_site_held(&stats);
    // The same session on both sides of the cut: one publisher throughout.
    assert_eq!(stats.gateway.publisher_changes, [0, 0]);
}

/// Kills one site's gateway (SIGKILL: no clean shutdown, stale shared
/// memory) and starts it again a second later.
fn restart(scene: &Scene, gateways: &mut [Proc; 2], configs: &[PathBuf; 2], site: usize) {
    gateways[site].signal(libc::SIGKILL);
    let _ = gateways[site].wait(scene);
    std::thread::sleep(Duration::from_millis(1000));
    let name = ["gatewayd-robot-site-2", "gatewayd-operator-site-2"][site];
    gateways[site] = scene.gateway_named(&configs[site], name);
}

#[test]
fn the_operator_sites_gateway_killed_and_restarted_is_rejoined() {
    let (robot_rx, operator_rx, stats) =
        cut_and_restore("link-restart-operator", |scene, _, gateways, configs| {
            restart(scene, gateways, configs, 1)
        });
    check_held_then_resumed("robot", &robot_rx);
    check_gap_then_resumed("operator", &operator_rx);
    check_robot_site_held(&stats);
    // The restarted site opened a new Zenoh session: a new publisher, once.
    assert_eq!(stats.gateway.publisher_changes, [1, 0]);
}

/// The listening site: the operator's site reconnects to the new one.
#[test]
fn the_robot_sites_gateway_killed_and_restarted_is_rejoined() {
    let (robot_rx, operator_rx, _) =
        cut_and_restore("link-restart-robot", |scene, _, gateways, configs| {
            restart(scene, gateways, configs, 0)
        });
    check_gap_then_resumed("robot", &robot_rx);
    check_held_then_resumed("operator", &operator_rx);
}

/// Appends `line` to a site config's `[link]` (its last section).
fn append_to_link(config: &std::path::Path, line: &str) {
    let text = std::fs::read_to_string(config).expect("site config");
    std::fs::write(config, format!("{text}{line}\n")).expect("site config");
}

/// Blocks until the gateway's latest link line (one a second) counts at
/// least `n` local samples relayed (watchdog-bounded).
fn wait_for_relayed(scene: &Scene, gw: &Proc, n: u64) {
    let relayed = |log: &str| {
        let after = log.rsplit_once("relayed ")?.1;
        let digits = after.split(|c: char| !c.is_ascii_digit()).next()?;
        digits.parse::<u64>().ok()
    };
    let start = Instant::now();
    while relayed(&gw.log_text()).is_none_or(|r| r < n) {
        assert!(
            start.elapsed() < scene.remaining(),
            "watchdog: fewer than {n} samples relayed\n{}",
            gw.log_text()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `link.low-latency` at the robot's site only. Zenoh would fall back to
/// its standard transport without QoS, on which the operator -> robot
/// direction stopped after about 2 s under load. Each site refuses the
/// other's samples instead, by name and from the first: neither peer gets
/// a real sample while the settings differ. The operator's site restarted
/// with the robot site's setting is heard, without restarting the robot's.
#[test]
fn low_latency_at_one_site_only_is_refused_by_name_until_the_sites_agree() {
    let scene = Scene::new("link-ll-one");
    let endpoint = format!("udp/127.0.0.1:{}", free_port("udp"));
    let configs = site_configs(&scene, "event", &endpoint, &endpoint, "");
    append_to_link(&configs[0], "low-latency = true");
    let (mut gateways, [mut robot, mut operator]) = start_sites(&scene, &configs);
    const NAMED: &str = "link.low-latency differs between the sites";
    // The peers find each other over the link's presence and send: each
    // site relays its own, and refuses what the fallen-back transport
    // carries of the other's (a direction of it stops within a second or
    // two here, so that may be few).
    for gw in &gateways {
        gw.wait_for_log(&scene, NAMED);
        wait_for_relayed(&scene, gw, 1000);
    }
    // A fixed config is a clean restart (SIGTERM: the session closes). A
    // site on the standard transport without QoS killed instead stalled
    // the other's one Zenoh worker for 5 s here (Zenoh blocking on a
    // message to the dead session), and its next session was not heard.
    append_to_link(&configs[1], "low-latency = true");
    gateways[1].signal(libc::SIGTERM);
    gateways[1].wait_success(&scene);
    gateways[1] = scene.gateway_named(&configs[1], "gatewayd-operator-site-2");
    let [g0, g1] = &mut gateways;
    scene.finish(&mut [&mut robot, &mut operator], &mut [g0, g1]);

    let robot_site = site_stats(&scene, "robot-site").gateway.link;
    assert!(robot_site.mismatched > 0, "{robot_site:?}");
    assert_eq!(robot_site.rejected, 0, "{robot_site:?}");
    // The restarted site agrees: nothing refused there, and no error.
    let operator_site = site_stats(&scene, "operator-site").gateway.link;
    assert_eq!(operator_site.mismatched, 0, "{operator_site:?}");
    assert!(operator_site.received > 1000, "{operator_site:?}");
    assert!(!gateways[1].log_text().contains(NAMED));
    for (what, rx) in [("robot", "robot_rx.npy"), ("operator", "operator_rx.npy")] {
        let rows = read_rows(&scene.dir.join(rx));
        check_safe_and_ordered(what, &rows);
        let first = rows
            .iter()
            .position(|r| r.flags & REAL != 0)
            .unwrap_or_else(|| panic!("{what}: no real sample once the sites agree"));
        assert!(
            rows[first].sequence >= 1000,
            "{what}: a real sample ({}) while the sites disagreed",
            rows[first].sequence
        );
        let real = rows[first..].iter().filter(|r| r.flags & REAL != 0).count();
        assert!(
            real > 1000,
            "{what}: {real} real samples once the sites agree"
        );
    }
}

/// The operator's site killed and restarted over UDP on the low-latency
/// transport (both sites), with no proxy between them: the robot's site
/// learns of the dead session from its lease alone.
#[test]
fn the_operator_sites_gateway_killed_and_restarted_is_rejoined_on_the_low_latency_transport() {
    let scene = Scene::new("link-restart-operator-ll");
    let endpoint = format!("udp/127.0.0.1:{}", free_port("udp"));
    let configs = site_configs(&scene, "event", &endpoint, &endpoint, "low-latency = true");
    let (mut gateways, [mut robot, mut operator]) = start_sites(&scene, &configs);
    gateways[0].wait_for_log(&scene, "stream started");
    std::thread::sleep(Duration::from_millis(2000));
    restart(&scene, &mut gateways, &configs, 1);
    let [g0, g1] = &mut gateways;
    scene.finish(&mut [&mut robot, &mut operator], &mut [g0, g1]);
    check_held_then_resumed("robot", &read_rows(&scene.dir.join("robot_rx.npy")));
    check_gap_then_resumed("operator", &read_rows(&scene.dir.join("operator_rx.npy")));
    check_robot_site_held(&site_stats(&scene, "robot-site"));
}

/// Zenoh panics on a `ZENOH_RUNTIME` it cannot read; a gateway with a link
/// refuses it by name instead (exit 2), at `--check-config` and at a start,
/// and takes a valid one.
#[test]
fn a_zenoh_runtime_zenoh_cannot_read_is_refused_by_name_not_a_crash() {
    let scene = Scene::new("zenoh-runtime");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port("tcp"));
    let [robot_site, _] = site_configs(&scene, "event", &endpoint, &endpoint, "");
    for (value, refused) in [
        ("(rx: (nonsense: 1))", true),
        ("garbage(", true),
        ("(tx: (worker_threads: 2))", false),
    ] {
        // A start is tried only where it must be refused: a valid value
        // would serve until killed.
        let checks: &[bool] = if refused { &[true, false] } else { &[true] };
        for &check in checks {
            let mut cmd = std::process::Command::new(harness::GATEWAYD);
            if check {
                cmd.arg("--check-config");
            }
            let out = cmd
                .arg("--config")
                .arg(&robot_site)
                .env("ZENOH_RUNTIME", value)
                .output()
                .expect("run gatewayd");
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(!stderr.contains("panicked"), "{value}: {stderr}");
            if refused {
                assert_eq!(out.status.code(), Some(2), "{value}: {stderr}");
                assert!(
                    stderr.contains(&format!("ZENOH_RUNTIME=`{value}`")),
                    "{value}: {stderr}"
                );
            } else {
                assert!(out.status.success(), "{value}: {stderr}");
            }
        }
    }
}
