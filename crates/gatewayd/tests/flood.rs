//! A publisher flooding the operator input (a thread of this test process,
//! as fast as it can) does not starve the robot's stream: every robot sample
//! still reaches its receiver, in order, most of them real, and SIGTERM in
//! the middle of the flood still stops the gateway cleanly.

mod harness;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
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
    let stop = Arc::new(AtomicBool::new(false));
    let flooder = flood(format!("{}-flooder", scene.name), op_in, Arc::clone(&stop));
    // This process stands in for the operator: it receives the robot's stream.
    let (node, _, _) = create_node(&format!("{}-operator", scene.name)).expect("node");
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
    loop {
        std::thread::sleep(Duration::from_micros(200));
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
    gw.wait_success(&scene);
    stop.store(true, Ordering::Relaxed);
    let flooded = flooder.join().expect("flooder");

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
        "flood: {flooded} operator samples sent, {} received; robot {} forwarded, {} substituted, {} held",
        op.received, rb.forwarded, rb.substituted, rb.held
    );
}

/// Floods `service` from a thread of its own until `stop`; returns how many
/// samples it sent. The thread runs under `SCHED_IDLE`: on a machine with
/// two cores a flooder at normal priority takes one, the gateway's loop
/// the other, and the robot peer waits for the scheduler, late by
/// milliseconds, which would test the machine rather than the gateway. At
/// idle priority the flood takes every cycle nothing else wants, still a
/// flood (the test asserts what the gateway received of it), and the peer
/// sends on time.
fn flood(node_name: String, service: String, stop: Arc<AtomicBool>) -> JoinHandle<u64> {
    std::thread::spawn(move || {
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: sets the calling thread's own policy from a valid struct.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) };
        assert_eq!(rc, 0, "SCHED_IDLE: {}", std::io::Error::last_os_error());
        let (node, _, _) = create_node(&node_name).expect("node");
        let tx = SampleSender::open(&node, &service, 1024, 1).expect("flood publisher");
        let values = [0.01; 9];
        let mut sent = 0u64;
        while !stop.load(Ordering::Relaxed) {
            let s = Sample::real(Side::Operator, sent, sent, &values).expect("sample");
            if tx.send(&s).is_ok() {
                sent += 1;
            }
        }
        sent
    })
}
