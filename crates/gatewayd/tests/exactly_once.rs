//! Under 30 % Bernoulli loss plus bursts, every sequence number reaches the
//! receiving peer exactly once, in order, real or flagged PREDICTED, and
//! every force inside the envelope.

mod harness;

use harness::Scene;
use harness::stream::{check_both_ways, impaired_args};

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
    scene.finish(&mut [&mut robot, &mut operator], &mut [&mut gw]);

    check_both_ways(&scene.dir);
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
