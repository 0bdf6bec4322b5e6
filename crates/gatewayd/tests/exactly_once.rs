//! Under 30 % Bernoulli loss plus bursts, every sequence number reaches the
//! receiving peer exactly once, in order, real or flagged PREDICTED, and
//! every force inside the envelope.

mod harness;

use harness::Scene;
use harness::stream::{check_stream, impaired_args};

fn exactly_once(name: &str, wait: &str, overrides: &[(&str, &str)]) {
    let scene = Scene::new(&format!("exactly-once-{name}"));
    let config = scene.config(wait, overrides);
    let mut gw = scene.gateway(&config);
    let d = scene.dir.display().to_string();
    let mut op_args = impaired_args("11");
    op_args.extend([
        format!("--record={d}/operator_rx.npy"),
        format!("--record-sent={d}/operator_tx.npy"),
    ]);
    let mut rb_args = impaired_args("12");
    rb_args.extend([
        format!("--record={d}/robot_rx.npy"),
        format!("--record-sent={d}/robot_tx.npy"),
    ]);
    let op_refs: Vec<&str> = op_args.iter().map(String::as_str).collect();
    let rb_refs: Vec<&str> = rb_args.iter().map(String::as_str).collect();
    let mut robot = scene.peer(&config, "robot", &rb_refs);
    let mut operator = scene.peer(&config, "operator", &op_refs);
    robot.wait_success(&scene);
    operator.wait_success(&scene);
    gw.signal(libc::SIGTERM);
    gw.wait_success(&scene);

    // The robot received the operator's stream, and vice versa.
    check_stream(
        &scene.dir.join("robot_rx.npy"),
        &scene.dir.join("operator_tx.npy"),
    );
    check_stream(
        &scene.dir.join("operator_rx.npy"),
        &scene.dir.join("robot_tx.npy"),
    );
}

#[test]
fn every_sequence_arrives_exactly_once_event_driven() {
    exactly_once("event", "event", &[]);
}

#[test]
fn every_sequence_arrives_exactly_once_spinning() {
    exactly_once("spin", "spin", &[]);
}

/// The same with both chains under `select = "stacked"`: every member
/// predicts every miss and the late truths refit the combination while the
/// stream runs.
#[test]
fn every_sequence_arrives_exactly_once_with_the_stacked_selection() {
    let members = r#"[{ kind = "linear" }, { kind = "zoh" }]
select = "stacked""#;
    exactly_once("stacked", "event", &[("members", members)]);
}
