//! The live view (`[live]`) under a viewer: Foxglove's own WebSocket client
//! library (tools/viewer-check/check-live.mjs) subscribes to every channel
//! while the peers stream under loss, decodes each message with its
//! advertised schema, and the streams still arrive exactly once, beside a
//! viewer that never reads.

mod harness;

use std::io::Write;
use std::net::TcpStream;
use std::process::Command;

use harness::stream::{SAMPLES, check_both_ways, impaired_args};
use harness::viewer::{LiveCheck, stalled_viewer, viewer_check};
use harness::{Proc, Scene};

const RATE_HZ: u64 = 50;

/// A gateway serving `[live]` on a port the OS picks: it and the URL.
fn live_gateway(scene: &Scene) -> (std::path::PathBuf, Proc, String) {
    let config = scene.config("event", &[]);
    let mut text = std::fs::read_to_string(&config).unwrap();
    text.push_str(&format!(
        "\n[live]\nlisten = \"127.0.0.1:0\"\nrate-hz = {RATE_HZ}\n"
    ));
    std::fs::write(&config, text).unwrap();
    let gw = scene.gateway(&config);
    gw.wait_for_log(scene, "live view on ws://");
    let url = gw
        .log_text()
        .split_whitespace()
        .find(|w| w.starts_with("ws://"))
        .unwrap()
        .trim_end_matches(|c: char| !c.is_ascii_digit())
        .to_owned();
    (config, gw, url)
}

/// Both peers, impaired, recording what they sent and received.
fn peers(scene: &Scene, config: &std::path::Path) -> [Proc; 2] {
    let d = scene.dir.display().to_string();
    ["robot", "operator"].map(|side| {
        let mut args = impaired_args(if side == "robot" { "22" } else { "21" });
        args.extend([
            format!("--record={d}/{side}_rx.npy"),
            format!("--record-sent={d}/{side}_tx.npy"),
        ]);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        scene.peer(config, side, &refs)
    })
}

/// How long a viewer listens at the most: it stops when the gateway stops
/// (the server closes the connection), once the peers have streamed
/// `SAMPLES` samples; this only bounds a hang, under the harness' watchdog.
const LISTEN_AT_MOST_S: &str = "90";

#[test]
fn a_foxglove_client_decodes_every_live_channel_while_the_streams_arrive_exactly_once() {
    let Some(checker) = viewer_check("check-live.mjs") else {
        return;
    };
    let scene = Scene::new("live");
    let (config, mut gw, url) = live_gateway(&scene);

    // A hostile client first: bytes that are no WebSocket handshake.
    let addr = url.trim_start_matches("ws://");
    let mut junk = TcpStream::connect(addr).unwrap();
    junk.write_all(b"GET / HTTP/1.1\r\nUpgrade: nonsense\r\n\r\n\xff\xfe\x00")
        .unwrap();
    drop(junk);

    // And one that subscribes to everything, then stops reading.
    let stalled = stalled_viewer(addr);
    let client = LiveCheck::start(&checker, &[&url, LISTEN_AT_MOST_S], &[]);
    let [mut robot, mut operator] = peers(&scene, &config);
    scene.finish(&mut [&mut robot, &mut operator], &mut [&mut gw]);
    let (ok, report) = client.report();
    drop(stalled);
    // The whole stream ran while the viewer listened.
    let seconds = report["seconds"].as_f64().unwrap();
    assert!(seconds >= SAMPLES as f64 / 1000.0, "{report:#}");
    check_both_ways(&scene.dir);
    assert!(ok, "{report:#}");
    assert_eq!(report["server"], "tactile gatewayd");
    let channels = report["channels"].as_array().unwrap();
    assert_eq!(channels.len(), 6, "{channels:#?}");
    let get = |topic: &str| channels.iter().find(|c| c["topic"] == topic).unwrap();
    for topic in ["/operator/in", "/operator/out", "/robot/in", "/robot/out"] {
        let c = get(topic);
        assert_eq!(
            (
                &c["messageEncoding"],
                &c["schemaEncoding"],
                &c["schemaName"]
            ),
            (
                &"ros1".into(),
                &"ros1msg".into(),
                &if topic.starts_with("/operator") {
                    "tactile.OperatorSample.v1"
                } else {
                    "tactile.RobotSample.v1"
                }
                .into()
            ),
            "{c}"
        );
        // The channels by name, as the schema gives them.
        assert_eq!(c["last"]["fields"][8], "f_z", "{c}");
        // Decimated: about RATE_HZ a second while the stream runs, never more.
        let count = c["count"].as_u64().unwrap();
        let at_most = (RATE_HZ as f64 * seconds).ceil() as u64 + 1;
        assert!(count >= RATE_HZ, "{topic}: {count}");
        assert!(count <= at_most, "{topic}: {count} > {at_most}");
        assert_eq!(c["last"]["channel_count"], 9, "{c}");
        assert_eq!(c["last"]["version"], 1, "{c}");
    }
    for (topic, schema) in [
        ("/events", "tactile.GatewayEvent.v1"),
        ("/stats", "tactile.StatsSnapshot.v1"),
    ] {
        let c = get(topic);
        assert_eq!(c["schemaEncoding"], "jsonschema", "{c}");
        assert_eq!(c["schemaName"], schema, "{c}");
        assert!(c["count"].as_u64().unwrap() > 0, "{c}");
    }
    assert_eq!(
        get("/stats")["maxLiveClients"],
        2,
        "this client and the stalled one, counted"
    );
}

/// A real browser on the live view: headless Chromium runs
/// tools/viewer-check/live.html, which speaks the Foxglove WebSocket
/// protocol with the browser's own WebSocket and decodes what arrives.
#[test]
fn a_headless_chromium_page_receives_every_live_channel() {
    let Some(checker) = viewer_check("check-browser.mjs") else {
        return;
    };
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "chromium".to_owned());
    if !Command::new(&chromium)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
    {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "CI=true needs Chromium ({chromium})"
        );
        eprintln!("skipping: no Chromium ({chromium})");
        return;
    }
    let scene = Scene::new("live-browser");
    let (config, mut gw, url) = live_gateway(&scene);
    let browser = LiveCheck::start(
        &checker,
        &[&url, LISTEN_AT_MOST_S],
        &[("CHROMIUM", &chromium)],
    );
    let [mut robot, mut operator] = peers(&scene, &config);
    scene.finish(&mut [&mut robot, &mut operator], &mut [&mut gw]);
    let (ok, report) = browser.report();
    check_both_ways(&scene.dir);
    assert!(ok, "{report:#}");
    assert!(
        report["userAgent"]
            .as_str()
            .unwrap()
            .contains("HeadlessChrome")
    );
    assert_eq!(report["server"], "tactile gatewayd");
    let channels = report["channels"].as_object().unwrap();
    assert_eq!(channels.len(), 6, "{channels:#?}");
    for topic in ["/operator/in", "/operator/out", "/robot/in", "/robot/out"] {
        let c = &channels[topic];
        assert!(c["count"].as_u64().unwrap() >= RATE_HZ, "{topic}: {c}");
        assert_eq!(
            (&c["version"], &c["channelCount"]),
            (&1.into(), &9.into()),
            "{c}"
        );
    }
    assert!(channels["/stats"]["count"].as_u64().unwrap() > 0);
    assert_eq!(channels["/stats"]["liveClients"], 1);
}

/// A port already taken (another gateway's live view, say) stops the start
/// with the address named, exit status 1, before anything is forwarded.
#[test]
fn a_live_port_in_use_is_refused_by_name() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let scene = Scene::new("live-port-taken");
    let config = scene.config("event", &[]);
    let mut text = std::fs::read_to_string(&config).unwrap();
    text.push_str(&format!("\n[live]\nlisten = \"127.0.0.1:{port}\"\n"));
    std::fs::write(&config, text).unwrap();
    let out = Command::new(harness::GATEWAYD)
        .arg("--config")
        .arg(&config)
        .output()
        .expect("run gatewayd");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!("cannot serve the live view on 127.0.0.1:{port}")),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}
