//! Lifecycle, rejection, scoring and recording, with real gatewayd and peer
//! processes over iceoryx2.

mod harness;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use harness::{PREDICTED, REAL, Scene, last_stats, read_mcap, read_rows, samples};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use tactile_signal::{Sample, SampleFlags, Schema, Side};

fn peer_args(samples: u64, seed: u64, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = vec![
        "--samples".into(),
        samples.to_string(),
        "--seed".into(),
        seed.to_string(),
    ];
    v.extend(extra.iter().map(|s| (*s).to_owned()));
    v
}

fn refs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn malformed_samples_are_rejected_counted_and_never_forwarded() {
    let scene = Scene::new("malformed");
    let config = scene.config("event", &[]);
    let mut gw = scene.gateway(&config);
    let d = scene.dir.display().to_string();
    let rb = peer_args(1500, 2, &["--wait-for-peers-s", "60", "--linger-ms", "600"]);
    let mut rb = rb;
    rb.push(format!("--record={d}/robot_rx.npy"));
    let op = peer_args(
        1500,
        1,
        &[
            "--wait-for-peers-s",
            "60",
            "--linger-ms",
            "600",
            "--malformed-every",
            "7",
        ],
    );
    let mut robot = scene.peer(&config, "robot", &refs(&rb));
    let mut operator = scene.peer(&config, "operator", &refs(&op));
    robot.wait_success(&scene);
    operator.wait_success(&scene);
    gw.signal(libc::SIGTERM);
    gw.wait_success(&scene);

    // Every 7th sample after the 20-sample handshake was sent with a NaN.
    let expected = (20..1500u64).filter(|k| (k + 1) % 7 == 0).count() as u64;
    let rows = read_rows(&scene.dir.join("robot_rx.npy"));
    assert!(
        rows.iter().all(|r| r.values.iter().all(|v| v.is_finite())),
        "a malformed value was forwarded"
    );
    let by_seq: BTreeMap<u64, u32> = rows.iter().map(|r| (r.sequence, r.flags)).collect();
    for k in (20..1500u64).filter(|k| (k + 1) % 7 == 0) {
        assert_eq!(
            by_seq.get(&k).map(|f| f & PREDICTED),
            Some(PREDICTED),
            "sequence {k} was not substituted"
        );
    }
    let recording = scene.recordings();
    let messages = read_mcap(&recording[0], false);
    let stats = last_stats(&messages);
    let operator_stats = &stats.directions[0];
    let counters = &operator_stats.counters;
    let non_finite = counters
        .malformed_by_reason()
        .find(|(l, _)| *l == "non_finite")
        .map(|(_, n)| n);
    assert_eq!(non_finite, Some(expected), "{:?}", counters.malformed);
    assert_eq!(counters.malformed_total(), expected);
    // The robot's stream was clean.
    assert_eq!(stats.directions[1].counters.malformed_total(), 0);
}

#[test]
fn online_accuracy_equals_an_offline_computation_over_the_recording() {
    let scene = Scene::new("accuracy");
    let config = scene.config("event", &[]);
    let mut gw = scene.gateway(&config);
    // Jitter far beyond the slack makes many true samples arrive late.
    let args = [
        "--wait-for-peers-s",
        "60",
        "--linger-ms",
        "600",
        "--loss",
        "0.1",
        "--jitter-us",
        "4000",
    ];
    let mut robot = scene.peer(&config, "robot", &refs(&peer_args(2500, 4, &args)));
    let mut operator = scene.peer(&config, "operator", &refs(&peer_args(2500, 3, &args)));
    robot.wait_success(&scene);
    operator.wait_success(&scene);
    gw.signal(libc::SIGTERM);
    gw.wait_success(&scene);

    let messages = read_mcap(&scene.recordings()[0], false);
    let online = last_stats(&messages);
    for (index, side) in [Side::Operator, Side::Robot].into_iter().enumerate() {
        let schema = Schema::paper_default(side);
        let in_topic = format!("/{}/in", side.name());
        let out_topic = format!("/{}/out", side.name());
        // Offline: walk the recording in order; a valid input whose sequence
        // was already published as a substitute is a late truth, scored once.
        // Beside each substitute, the hold it replaced: the last real output.
        let mut substitutes: BTreeMap<u64, (Sample, [f64; 16])> = BTreeMap::new();
        let mut last_real = None;
        let mut scored = BTreeSet::new();
        let n = schema.len();
        let mut hits = vec![0u64; n];
        let mut sq = vec![0f64; n];
        let mut hold_sq = vec![0f64; n];
        for m in &messages {
            if m.topic != in_topic && m.topic != out_topic {
                continue;
            }
            let s = Sample::from_le_bytes(&m.data).expect("sample");
            if m.topic == out_topic {
                if s.sample_flags().contains(SampleFlags::PREDICTED) {
                    substitutes.insert(s.sequence, (s, last_real.unwrap_or(s.values)));
                } else {
                    last_real = Some(s.values);
                }
                continue;
            }
            // The gateway also refuses inputs outside the harness config's
            // envelope (|force| above its force-limit of 20 N).
            let outside = s.values[6..9].iter().any(|f| f.abs() > 20.0);
            if s.validate(&schema).is_err() || outside {
                continue;
            }
            if let Some((sub, hold)) = substitutes.get(&s.sequence)
                && scored.insert(s.sequence)
            {
                for c in 0..n {
                    hold_sq[c] += (hold[c] - s.values[c]).powi(2);
                    let err = (sub.values[c] - s.values[c]).abs();
                    // acc_range with the default scale: twice the schema limit.
                    hits[c] += u64::from(err <= 0.1 * (2.0 * schema.channels[c].limit));
                    sq[c] += err * err;
                }
            }
        }
        let d = &online.directions[index];
        assert!(
            scored.len() > 50,
            "{}: only {} late samples scored",
            side.name(),
            scored.len()
        );
        assert_eq!(
            d.counters.late_scored,
            scored.len() as u64,
            "{}",
            side.name()
        );
        for c in 0..n {
            let ch = &d.channels[c];
            assert_eq!(ch.scored, scored.len() as u64);
            assert_eq!(ch.hits_range, hits[c], "{} {}", side.name(), ch.name);
            // The share itself passed through JSON, which may move its last bit.
            let offline_acc = hits[c] as f64 / scored.len() as f64;
            let online_acc = ch.acc_range.expect("acc_range");
            assert!(
                (online_acc - offline_acc).abs() <= 4.0 * f64::EPSILON,
                "{online_acc} vs {offline_acc}"
            );
            let offline_rmse = (sq[c] / scored.len() as f64).sqrt();
            let online_rmse = ch.rmse.expect("rmse");
            assert!(
                (online_rmse - offline_rmse).abs()
                    <= 1e-12 * offline_rmse.max(1e-300) * scored.len() as f64,
                "{} {}: rmse {online_rmse} online vs {offline_rmse} offline",
                side.name(),
                ch.name
            );
            let offline_hold = (hold_sq[c] / scored.len() as f64).sqrt();
            let online_hold = ch.hold_rmse.expect("hold_rmse");
            assert!(
                (online_hold - offline_hold).abs()
                    <= 1e-12 * offline_hold.max(1e-300) * scored.len() as f64,
                "{} {}: hold rmse {online_hold} online vs {offline_hold} offline",
                side.name(),
                ch.name
            );
        }
    }
}

#[test]
fn a_peer_killed_with_sigkill_and_restarted_resumes_the_stream() {
    let scene = Scene::new("peer-kill");
    let config = scene.config("event", &[]);
    let mut gw = scene.gateway(&config);
    let d = scene.dir.display().to_string();
    let mut rb = peer_args(600_000, 2, &["--linger-ms", "100"]);
    rb.push(format!("--record={d}/robot_rx.npy"));
    let mut robot = scene.peer(&config, "robot", &refs(&rb));
    let first = scene.peer(
        &config,
        "operator",
        &refs(&peer_args(600_000, 1, &["--wait-for-peers-s", "60"])),
    );
    gw.wait_for_log(&scene, "stream started side=\"operator\"");
    first.signal(libc::SIGKILL);
    gw.wait_for_log(
        &scene,
        "stream lost: no sample within the stream timeout side=\"operator\"",
    );
    drop(first);
    let mut second = scene.peer(
        &config,
        "operator",
        &refs(&peer_args(
            500,
            5,
            &["--wait-for-peers-s", "60", "--linger-ms", "500"],
        )),
    );
    second.wait_success(&scene);
    robot.signal(libc::SIGTERM);
    robot.wait_success(&scene);
    gw.signal(libc::SIGTERM);
    gw.wait_success(&scene);

    let log = gw.log_text();
    assert_eq!(
        log.matches("stream started side=\"operator\"").count(),
        2,
        "{log}"
    );
    // After the restart the robot receives the new session 0..500 once each.
    let rows = read_rows(&scene.dir.join("robot_rx.npy"));
    let restart = rows
        .windows(2)
        .position(|w| w[1].sequence < w[0].sequence)
        .expect("a restarted session")
        + 1;
    let resumed: Vec<u64> = rows[restart..]
        .iter()
        .map(|r| r.sequence)
        .take_while(|s| *s < 500)
        .collect();
    assert_eq!(resumed, (0..500).collect::<Vec<_>>());
    assert!(rows[restart..].iter().any(|r| r.flags & REAL != 0));
    // The recording names each input's publisher: the operator's two peers.
    let messages = read_mcap(&scene.recordings()[0], false);
    let publishers: Vec<serde_json::Value> = messages
        .iter()
        .filter(|m| m.topic == "/events")
        .map(|m| serde_json::from_slice(&m.data).expect("event JSON"))
        .filter(|e: &serde_json::Value| e["event"] == "input-publisher" && e["side"] == "operator")
        .collect();
    assert_eq!(publishers.len(), 2, "{publishers:?}");
    assert_eq!(publishers[1]["previous"], publishers[0]["publisher"]);
    assert_ne!(publishers[1]["publisher"], publishers[0]["publisher"]);
    assert_eq!(publishers[1]["changes"], 1);
}

#[test]
fn a_gateway_killed_with_sigkill_is_restarted_cleans_stale_resources_and_resumes() {
    let scene = Scene::new("gateway-kill");
    let config = scene.config("event", &[]);
    let first = scene.gateway(&config);
    let d = scene.dir.display().to_string();
    let mut rb = peer_args(
        600_000,
        2,
        &["--wait-for-peers-s", "60", "--linger-ms", "100"],
    );
    rb.push(format!("--record={d}/robot_rx.npy"));
    let mut robot = scene.peer(&config, "robot", &refs(&rb));
    let mut operator = scene.peer(
        &config,
        "operator",
        &refs(&peer_args(600_000, 1, &["--wait-for-peers-s", "60"])),
    );
    first.wait_for_log(&scene, "stream started side=\"operator\"");
    first.wait_for_log(&scene, "stream started side=\"robot\"");
    first.signal(libc::SIGKILL);
    drop(first);
    assert!(
        dead_nodes(&scene.name) >= 1,
        "SIGKILL should leave the gateway's node behind"
    );
    let mut second = scene.gateway(&config);
    second.wait_for_log(&scene, "stale iceoryx2 resources");
    second.wait_for_log(&scene, "stream started side=\"operator\"");
    second.wait_for_log(&scene, "stream started side=\"robot\"");
    assert_eq!(
        dead_nodes(&scene.name),
        0,
        "the killed gateway's node was not cleaned up"
    );
    // Let a few hundred samples through the new gateway.
    second.wait_for_log(&scene, "operator: rx");
    operator.signal(libc::SIGTERM);
    robot.signal(libc::SIGTERM);
    operator.wait_success(&scene);
    robot.wait_success(&scene);
    second.signal(libc::SIGTERM);
    second.wait_success(&scene);
    let rows = read_rows(&scene.dir.join("robot_rx.npy"));
    // A gap (the dead gateway) followed by real samples from the new one.
    let gap = rows
        .windows(2)
        .position(|w| w[1].sequence > w[0].sequence + 1)
        .expect("the outage");
    assert!(
        rows[gap + 1..]
            .iter()
            .filter(|r| r.flags & REAL != 0)
            .count()
            > 100
    );
}

fn service_exists(name: &str, pattern: MessagingPattern) -> bool {
    let service = ServiceName::new(name).expect("service name");
    ipc::Service::does_exist(&service, Config::global_config(), pattern).expect("service lookup")
}

#[test]
fn sigterm_leaves_no_stale_resources() {
    let scene = Scene::new("sigterm");
    let config = scene.config("spin", &[]);
    let mut gw = scene.gateway(&config);
    let args = ["--wait-for-peers-s", "60", "--linger-ms", "100"];
    let mut robot = scene.peer(&config, "robot", &refs(&peer_args(300, 2, &args)));
    let mut operator = scene.peer(&config, "operator", &refs(&peer_args(300, 1, &args)));
    robot.wait_success(&scene);
    operator.wait_success(&scene);
    assert!(service_exists(
        &format!("{}/operator/in", scene.name),
        MessagingPattern::PublishSubscribe
    ));
    gw.signal(libc::SIGTERM);
    gw.wait_success(&scene);
    for topic in [
        "operator/in",
        "operator/out",
        "robot/in",
        "robot/out",
        "stats",
    ] {
        let name = format!("{}/{topic}", scene.name);
        assert!(
            !service_exists(&name, MessagingPattern::PublishSubscribe),
            "{name} pub-sub left behind"
        );
        assert!(
            !service_exists(&name, MessagingPattern::Event),
            "{name} event left behind"
        );
    }
    assert_eq!(dead_nodes(&scene.name), 0, "dead nodes of this test remain");
}

fn dead_nodes(prefix: &str) -> usize {
    let mut dead = 0;
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state
            && view
                .details()
                .as_ref()
                .is_some_and(|d| d.name().as_str().starts_with(prefix))
        {
            dead += 1;
        }
        CallbackProgression::Continue
    })
    .expect("node list");
    dead
}

#[test]
fn the_recording_of_a_killed_gateway_is_readable_up_to_about_a_second_before_the_kill() {
    let scene = Scene::new("mcap-kill");
    let config = scene.config("event", &[("flush-interval-ms", "200")]);
    let gw = scene.gateway(&config);
    let d = scene.dir.display().to_string();
    let mut rb = peer_args(
        600_000,
        2,
        &["--wait-for-peers-s", "60", "--linger-ms", "100"],
    );
    rb.push(format!("--record={d}/robot_rx.npy"));
    let mut robot = scene.peer(&config, "robot", &refs(&rb));
    let mut operator = scene.peer(
        &config,
        "operator",
        &refs(&peer_args(600_000, 1, &["--wait-for-peers-s", "60"])),
    );
    let started = "stream started side=\"operator\"";
    gw.wait_for_log(&scene, started);
    // Two periodic summaries after the stream started: it has run for about
    // two seconds (the peers may take longer than that to start).
    let summaries_since_start = |log: &str| {
        log.find(started)
            .map_or(0, |at| log[at..].matches("operator: rx").count())
    };
    while summaries_since_start(&gw.log_text()) < 2 {
        assert!(
            !scene.remaining().is_zero(),
            "watchdog: no two summaries\n{}",
            gw.log_text()
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    gw.signal(libc::SIGKILL);
    drop(gw);
    operator.signal(libc::SIGTERM);
    robot.signal(libc::SIGTERM);
    operator.wait_success(&scene);
    robot.wait_success(&scene);

    let rows = read_rows(&scene.dir.join("robot_rx.npy"));
    let last_forwarded = rows.iter().map(|r| r.sequence).max().expect("rows");
    let messages = read_mcap(&scene.recordings()[0], true);
    let recorded = samples(&messages, "/operator/out");
    let last_recorded = recorded
        .iter()
        .map(|s| s.sequence)
        .max()
        .expect("recorded samples");
    // 1 kHz: one second is 1000 sequence numbers; the flush runs every 200 ms.
    assert!(
        last_recorded + 1200 >= last_forwarded,
        "recording ends at {last_recorded}, the gateway had forwarded {last_forwarded}"
    );
    assert!(recorded.len() > 500);
}

#[test]
fn bad_configs_fail_with_the_field_named_and_a_nonzero_exit() {
    let scene = Scene::new("bad-config");
    let good = std::fs::read_to_string(scene.config("event", &[])).expect("config");
    let cases: [(&str, String, &str); 8] = [
        (
            "deadline lead beyond a period",
            good.replace(
                "wait = \"event\"",
                "wait = \"event\"\ndeadline-lead-us = 5000",
            ),
            "gateway.deadline-lead-us",
        ),
        (
            "unknown key",
            good.replace("wait = \"event\"", "wait = \"event\"\nturbo = true"),
            "turbo",
        ),
        (
            "wrong type",
            good.replace("sample-period-us = 1000", "sample-period-us = \"fast\""),
            "sample-period-us",
        ),
        (
            "negative slack",
            good.replace("deadline-slack-us = 1500", "deadline-slack-us = -1"),
            "gateway.deadline-slack-us",
        ),
        (
            "bad wait",
            good.replace("wait = \"event\"", "wait = \"sometimes\""),
            "wait",
        ),
        (
            "public prometheus",
            good.replace(
                "log-interval-s = 1",
                "log-interval-s = 1\nprometheus-listen = \"0.0.0.0:9464\"",
            ),
            "metrics.prometheus-listen",
        ),
        (
            "flush too slow",
            good.replace("flush-interval-ms = 200", "flush-interval-ms = 5000"),
            "recording.flush-interval-ms",
        ),
        (
            "required bundle missing",
            good.replacen(
                "members = [{ kind = \"linear\" }, { kind = \"zoh\" }]",
                "members = [{ kind = \"onnx\", bundle = \"no/such/bundle\" }, { kind = \"zoh\" }]",
                1,
            ),
            "operator.predictor.members[0].bundle",
        ),
    ];
    for (what, text, field) in cases {
        let path = scene.dir.join("bad.toml");
        std::fs::write(&path, &text).expect("write");
        let out = std::process::Command::new(harness::GATEWAYD)
            .args(["--check-config", "--config"])
            .arg(&path)
            .output()
            .expect("run gatewayd");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {stderr}");
        assert!(
            stderr.contains(field),
            "{what}: `{field}` not named in: {stderr}"
        );
    }
    let out = std::process::Command::new(harness::GATEWAYD)
        .args(["--check-config", "--config"])
        .arg(scene.dir.join("edge.toml"))
        .output()
        .expect("run gatewayd");
    assert!(out.status.success());
}

#[test]
fn a_one_dof_side_refuses_a_nine_channel_bundle_naming_both_schemas_once() {
    let scene = Scene::new("one-dof-bundle");
    let good = std::fs::read_to_string(scene.config("event", &[])).expect("config");
    let bundle = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/robot-fc");
    // The robot side's chain only: the operator keeps its own.
    let (operator, robot) = good.split_at(good.find("[robot]\n").expect("robot table"));
    let robot = robot
        .replace("[robot]\n", "[robot]\nschema = \"one-dof\"\n")
        .replace(
            "members = [{ kind = \"linear\" }, { kind = \"zoh\" }]",
            &format!(
                "members = [{{ kind = \"onnx\", bundle = \"{}\" }}, {{ kind = \"zoh\" }}]",
                bundle.display()
            ),
        );
    let text = format!("{operator}{robot}");
    let path = scene.dir.join("one-dof.toml");
    std::fs::write(&path, &text).expect("write");
    // --check-config and a start refuse it alike, the cause said once.
    for check in [true, false] {
        let mut cmd = std::process::Command::new(harness::GATEWAYD);
        if check {
            cmd.arg("--check-config");
        }
        let out = cmd
            .arg("--config")
            .arg(&path)
            .output()
            .expect("run gatewayd");
        let stderr = String::from_utf8_lossy(&out.stderr);
        let line = stderr
            .lines()
            .find(|l| l.starts_with("gatewayd: "))
            .unwrap_or_else(|| panic!("no error line in {stderr}"));
        assert_ne!(out.status.code(), Some(0), "{stderr}");
        for part in [
            "robot.predictor",
            "the configured schema [p_x, v_x, f_x] (3 channels)",
            "the bundle's schema [p_x, p_y, p_z, v_x, v_y, v_z, f_x, f_y, f_z] (9 channels)",
        ] {
            assert_eq!(line.matches(part).count(), 1, "`{part}` once in: {line}");
        }
    }
}

#[test]
fn demo_peers_send_the_configured_schema() {
    let scene = Scene::new("one-dof-demo");
    let good = std::fs::read_to_string(scene.config("event", &[])).expect("config");
    let text = good
        .replace("[robot]\n", "[robot]\nschema = \"one-dof\"\n")
        .replace("[operator]\n", "[operator]\nschema = \"one-dof\"\n");
    let path = scene.dir.join("one-dof.toml");
    std::fs::write(&path, &text).expect("write");
    let out = std::process::Command::new(harness::GATEWAYD)
        .args(["--demo", "--demo-duration", "2", "--config"])
        .arg(&path)
        .current_dir(&scene.dir)
        .output()
        .expect("run gatewayd");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Vec<&str> = stdout
        .lines()
        .filter(|l| {
            l.trim_start().starts_with("operator: rx") || l.trim_start().starts_with("robot: rx")
        })
        .collect();
    assert!(!summary.is_empty(), "{stdout}");
    for line in summary {
        assert!(line.contains("malformed 0 "), "{line}");
        assert!(!line.contains("rx 0 "), "{line}");
    }
}

#[test]
fn sighup_while_the_gateway_sleeps_reloads_instead_of_stopping() {
    // Idle (no peers), the event loop sleeps in its WaitSet: each SIGHUP
    // interrupts that sleep, and must reload, not end the process.
    let scene = Scene::new("sighup-idle");
    let config = scene.config("event", &[]);
    let mut gw = scene.gateway(&config);
    gw.wait_for_log(&scene, "gatewayd running");
    for _ in 0..3 {
        let reloads = gw.log_text().matches("predictor reloaded").count();
        gw.signal(libc::SIGHUP);
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        while gw.log_text().matches("predictor reloaded").count() < reloads + 2 {
            assert!(
                std::time::Instant::now() < deadline,
                "no reload: {}",
                gw.log_text()
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }
    assert!(!gw.log_text().contains("stopped"), "{}", gw.log_text());
    gw.signal(libc::SIGTERM);
    gw.wait_success(&scene);
}
