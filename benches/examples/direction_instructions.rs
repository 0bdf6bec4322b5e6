//! Instruction counts of the gateway's per-sample logic, for callgrind.
//!
//! The gateway bench measures pass-through over iceoryx2, whose spinning
//! waits make instruction counts meaningless; this driver feeds one
//! [`Direction`] in-process instead: `N` samples of the paper's operator
//! schema at 1 ms, every 10th lost and every 7th of the others a period and
//! a half late (so each cycle forwards, substitutes and scores late truths),
//! predicted by the linear extrapolation (cheap, so the direction's own
//! work dominates):
//!
//! ```text
//! cargo build --release -p tactile-benches --example direction_instructions
//! valgrind --tool=callgrind --toggle-collect='*measured*' \
//!     target/release/examples/direction_instructions 20000
//! ```
//!
//! Divide the collected instructions by `N`.

use tactile_gatewayd::{
    Direction, DirectionParams, DirectionSink, Envelope, SafetyParams, StreamParams,
};
use tactile_predictor::LinearExtrapolation;
use tactile_signal::{Sample, Schema, Side};

const MS: u64 = 1_000_000;

#[derive(Debug, Default)]
struct Count {
    published: u64,
}

impl DirectionSink for Count {
    fn publish(&mut self, s: &Sample) {
        self.published += 1;
        std::hint::black_box(s);
    }
    fn record_input(&mut self, _: u64, _: &Sample) {}
    fn record_output(&mut self, _: u64, _: &Sample) {}
    fn event(&mut self, _: u64, _: tactile_gatewayd::DirectionEvent) {}
}

fn params() -> DirectionParams {
    let schema = Schema::paper_default(Side::Operator);
    let n = schema.len();
    DirectionParams {
        stream: StreamParams {
            period_ns: MS,
            slack_ns: MS / 2,
            stream_timeout_ns: 1000 * MS,
            reorder_capacity: 16,
            score_window: 256,
            forward_late: false,
            predict_ahead: true,
            resync_gap: 1000,
            anchor_window: 100,
        },
        safety: SafetyParams {
            max_predictions: 1_000_000,
            recover_samples: 1,
            variance_limit: 1e9,
            force_ramp_ns: 10 * MS,
            release_ramp_ns: 1,
            envelope: schema
                .channels
                .iter()
                .map(|c| Envelope {
                    min: -c.limit,
                    max: c.limit,
                    max_step: 2.0 * c.limit,
                })
                .collect(),
        },
        accuracy_range: vec![1.0; n],
        schema,
    }
}

fn sample(seq: u64) -> Sample {
    let v: Vec<f64> = (0..9).map(|c| (0.001 * (seq + c) as f64).sin()).collect();
    Sample::real(Side::Operator, seq, seq * MS, &v).expect("sample")
}

/// Arrival times: every 10th lost, every 7th of the rest 1.5 periods late.
fn arrivals(n: u64) -> Vec<(u64, Sample)> {
    let mut a: Vec<(u64, Sample)> = (0..n)
        .filter(|k| k % 10 != 9)
        .map(|k| (k * MS + if k % 7 == 3 { 3 * MS / 2 } else { 0 }, sample(k)))
        .collect();
    a.sort_by_key(|x| x.0);
    a
}

#[inline(never)]
fn measured(d: &mut Direction, arrivals: &[(u64, Sample)], sink: &mut Count) {
    for (t, s) in arrivals {
        d.poll(*t, sink);
        d.on_sample(*t, s, sink);
    }
}

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .map_or(20_000, |n| n.parse().expect("N"));
    let a = arrivals(n);
    let mut d = Direction::new(
        params(),
        Box::new(LinearExtrapolation::new(9, 32).expect("line")),
    );
    let mut sink = Count::default();
    measured(&mut d, &a, &mut sink);
    println!("{n} samples, {} published", sink.published);
}
