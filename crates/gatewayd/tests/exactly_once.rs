//! Under 30 % Bernoulli loss plus bursts, every sequence number reaches the
//! receiving peer exactly once, in order, real or flagged PREDICTED, and
//! every force inside the envelope.

mod harness;

use std::collections::BTreeMap;

use harness::{PREDICTED, REAL, Scene, read_rows};

const SAMPLES: u64 = 3000;
/// The harness config's `safety.force-limit`: a real sample beyond it is
/// outside the envelope, malformed, and substituted.
const FORCE_LIMIT: f64 = 20.0;
/// Force channels of the paper schema (`f_x f_y f_z`).
const FORCE_CHANNELS: std::ops::Range<usize> = 6..9;
/// `SampleFlags::DECAYED`: a real sample the envelope or the hold changed.
const DECAYED: u32 = 8;

fn check_stream(rx: &std::path::Path, sent: &std::path::Path) {
    let rows = read_rows(rx);
    let truth: BTreeMap<u64, [f64; 16]> = read_rows(sent)
        .into_iter()
        .map(|r| (r.sequence, r.values))
        .collect();
    assert_eq!(truth.len() as u64, SAMPLES);
    let mut seen = BTreeMap::new();
    for pair in rows.windows(2) {
        assert!(
            pair[0].sequence < pair[1].sequence,
            "out of order or repeated: {} then {}",
            pair[0].sequence,
            pair[1].sequence
        );
    }
    let mut predicted = 0;
    for r in &rows {
        assert!(
            seen.insert(r.sequence, r.flags).is_none(),
            "sequence {} delivered twice",
            r.sequence
        );
        let real = r.flags & REAL != 0;
        let pred = r.flags & PREDICTED != 0;
        assert!(
            real ^ pred,
            "sequence {} flags {:#x}: exactly one of REAL and PREDICTED",
            r.sequence,
            r.flags
        );
        assert!(
            r.values[FORCE_CHANNELS]
                .iter()
                .all(|f| f.is_finite() && f.abs() <= FORCE_LIMIT),
            "sequence {} force outside the envelope: {:?}",
            r.sequence,
            r.values
        );
        if real && r.flags & DECAYED == 0 {
            assert_eq!(
                r.values, truth[&r.sequence],
                "real sample {} altered",
                r.sequence
            );
        } else if r.sequence < SAMPLES {
            predicted += 1;
        }
    }
    for seq in 0..SAMPLES {
        assert!(seen.contains_key(&seq), "sequence {seq} never delivered");
    }
    assert!(
        predicted as f64 > 0.2 * SAMPLES as f64,
        "only {predicted} substitutes under 30 % loss"
    );
}

fn exactly_once(name: &str, wait: &str, overrides: &[(&str, &str)]) {
    let scene = Scene::new(&format!("exactly-once-{name}"));
    let config = scene.config(wait, overrides);
    let mut gw = scene.gateway(&config);
    let d = scene.dir.display().to_string();
    let common = |seed: &str| {
        vec![
            "--samples".to_owned(),
            SAMPLES.to_string(),
            "--seed".into(),
            seed.into(),
            "--loss".into(),
            "0.3".into(),
            "--burst-start".into(),
            "0.01".into(),
            "--burst-length".into(),
            "6".into(),
            "--jitter-us".into(),
            "2500".into(),
            "--wait-for-peers-s".into(),
            "60".into(),
            "--linger-ms".into(),
            "800".into(),
        ]
    };
    let mut op_args = common("11");
    op_args.extend([
        format!("--record={d}/operator_rx.npy"),
        format!("--record-sent={d}/operator_tx.npy"),
    ]);
    let mut rb_args = common("12");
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
