//! The exactly-once check of a received stream: under 30 % Bernoulli loss
//! plus bursts, every sequence number reaches the receiving peer exactly
//! once, in order, real or flagged PREDICTED, and every force inside the
//! envelope.

use std::collections::BTreeMap;

use super::{PREDICTED, REAL, read_rows};

/// Samples each peer sends.
pub const SAMPLES: u64 = 3000;
/// The harness config's `safety.force-limit`: a real sample beyond it is
/// outside the envelope, malformed, and substituted.
const FORCE_LIMIT: f64 = 20.0;
/// Force channels of the paper schema (`f_x f_y f_z`).
const FORCE_CHANNELS: std::ops::Range<usize> = 6..9;
/// `SampleFlags::DECAYED`: a real sample the envelope or the hold changed.
const DECAYED: u32 = 8;

/// Checks a peer's received record against the other peer's sent one.
pub fn check_stream(rx: &std::path::Path, sent: &std::path::Path) {
    let rows = read_rows(rx);
    let truth: BTreeMap<u64, [f64; 16]> = read_rows(sent)
        .into_iter()
        .map(|r| (r.sequence, r.values))
        .collect();
    assert_eq!(truth.len() as u64, SAMPLES);
    let mut seen = BTreeMap::new();
    check_ordered(&rx.display().to_string(), &rows);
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

/// The peers' arguments of these tests: [`SAMPLES`] samples under 30 %
/// Bernoulli loss plus bursts and 2.5 ms of jitter, from impairment seed `seed`.
pub fn impaired_args(seed: &str) -> Vec<String> {
    [
        "--samples",
        &SAMPLES.to_string(),
        "--seed",
        seed,
        "--loss",
        "0.3",
        "--burst-start",
        "0.01",
        "--burst-length",
        "6",
        "--jitter-us",
        "2500",
        "--wait-for-peers-s",
        "60",
        "--linger-ms",
        "800",
    ]
    .map(str::to_owned)
    .to_vec()
}

/// The robot received the operator's stream, and the operator the robot's
/// (the peers' records in `dir`).
pub fn check_both_ways(dir: &std::path::Path) {
    check_stream(&dir.join("robot_rx.npy"), &dir.join("operator_tx.npy"));
    check_stream(&dir.join("operator_rx.npy"), &dir.join("robot_tx.npy"));
}

/// Sequences strictly increasing: none out of order, none twice.
pub fn check_ordered(what: &str, rows: &[super::Row]) {
    for pair in rows.windows(2) {
        assert!(
            pair[0].sequence < pair[1].sequence,
            "{what}: out of order or repeated: {} then {}",
            pair[0].sequence,
            pair[1].sequence
        );
    }
}
