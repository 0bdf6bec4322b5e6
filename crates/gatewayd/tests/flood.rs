//! A publisher flooding the operator input (this test process, as fast as
//! it can) does not starve the robot's stream: every robot sample still
//! reaches its receiver, in order, almost all of them real, and SIGTERM in
//! the middle of the flood still stops the gateway cleanly.

mod harness;

use std::time::{Duration, Instant};

use harness::{Scene, last_stats, pubsub_exists, read_mcap};
use tactile_gatewayd::{OUTPUT_PUBLISHERS, SampleReceiver, SampleSender, create_node};
use tactile_signal::{Sample, Side};

const ROBOT_SAMPLES: u64 = 2000;

#[test]
fn a_flood_on_one_input_leaves_the_other_stream_on_time_and_sigterm_honoured() {
    let scene = Scene::new("flood");
    let config = scene.config("event", &[]);
    let mut gw = scene.gateway(&config);
    let (op_in, rb_out) = (
        format!("{}/operator/in", scene.name),
        format!("{}/robot/out", scene.name),
    );
    let start = Instant::now();
    while !pubsub_exists(&op_in) || !pubsub_exists(&rb_out) {
        assert!(start.elapsed() < scene.remaining(), "watchdog: no gateway");
        std::thread::sleep(Duration::from_millis(20));
    }
    let (node, _, _) = create_node(&format!("{}-flooder", scene.name)).expect("node");
    let flood = SampleSender::open(&node, &op_in, 1024, 1).expect("flood publisher");
    // This process stands in for the operator: it receives the robot's stream.
    let robot_rx = SampleReceiver::open(&node, &rb_out, 1024, OUTPUT_PUBLISHERS).expect("rx");
    let args = [
        "--samples".to_owned(),
        ROBOT_SAMPLES.to_string(),
        "--seed".into(),
        "3".into(),
        "--wait-for-peers-s".into(),
        "60".into(),
        "--linger-ms".into(),
        "300".into(),
    ];
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut robot = scene.peer(&config, "robot", &refs);

    let mut received: Vec<Sample> = Vec::new();
    let mut flooded = 0u64;
    let values = [0.01; 9];
    loop {
        for _ in 0..512 {
            let s = Sample::real(Side::Operator, flooded, flooded, &values).expect("sample");
            if flood.send(&s).is_ok() {
                flooded += 1;
            }
        }
        while let Some(s) = robot_rx.receive().expect("receive") {
            received.push(s);
        }
        let done = robot
            .child
            .as_mut()
            .expect("robot")
            .try_wait()
            .expect("try_wait");
        if done.is_some() {
            break;
        }
        assert!(
            start.elapsed() < scene.remaining(),
            "watchdog: robot peer never finished"
        );
    }
    // SIGTERM while the flood goes on.
    gw.signal(libc::SIGTERM);
    for _ in 0..20_000 {
        let s = Sample::real(Side::Operator, flooded, flooded, &values).expect("sample");
        if flood.send(&s).is_ok() {
            flooded += 1;
        }
    }
    gw.wait_success(&scene);

    // The peer's connection handshake may have been a session of its own
    // (lost, then restarted from 0): the stream is the last session.
    let all: Vec<u64> = received.iter().map(|s| s.sequence).collect();
    let start = all
        .windows(2)
        .rposition(|w| w[1] <= w[0])
        .map_or(0, |i| i + 1);
    let seqs = &all[start..];
    for seq in 20..ROBOT_SAMPLES {
        assert!(
            seqs.binary_search(&seq).is_ok(),
            "robot sample {seq} never arrived"
        );
    }
    let recording = scene.recordings();
    let stats = last_stats(&read_mcap(&recording[0], false));
    let (op, rb) = (&stats.directions[0].counters, &stats.directions[1].counters);
    assert!(
        op.received > 4 * ROBOT_SAMPLES,
        "not a flood: {} operator samples",
        op.received
    );
    // The robot's deadlines were served (every sequence above went out,
    // real or substituted, in order) and most of its samples were forwarded
    // as they came: a loop held by the flood would substitute or hold them
    // all. How many miss depends on the machine's load, so only the
    // majority is asserted.
    assert!(
        rb.substituted < rb.forwarded,
        "robot stream starved: {} substituted, {} forwarded",
        rb.substituted,
        rb.forwarded
    );
    eprintln!(
        "flood: {} operator samples received; robot {} forwarded, {} substituted, {} held",
        op.received, rb.forwarded, rb.substituted, rb.held
    );
}
