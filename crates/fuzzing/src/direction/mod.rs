//! The `Direction` state machine under arbitrary arrivals and clock ticks.

mod checker;
mod predictor;

use std::path::Path;

use arbitrary::{Arbitrary, Unstructured};
use tactile_gatewayd::{Config, Direction};
use tactile_signal::{Sample, SampleFlags, Side};

use checker::Checker;
use predictor::Choice;

/// Settings of one direction, mapped into ranges the resolver mostly
/// accepts; the resolver has the last word, so every run uses parameters a
/// real `edge.toml` could produce.
#[derive(Debug, Arbitrary)]
struct Knobs {
    schema: u8,
    slack_us: u16,
    timeout_ms: u16,
    reorder_capacity: u8,
    score_window: u8,
    resync_extra: u16,
    anchor_window: u8,
    forward_late: bool,
    predict_ahead: bool,
    max_predictions: u8,
    recover_samples: u8,
    variance_limit: u8,
    force_ramp_ms: u8,
    release_ramp_ms: u8,
    /// Position, velocity and force limit, in quarters.
    limits: [u8; 3],
    /// Position, velocity and force step, in hundredths.
    steps: [u8; 3],
}

impl Knobs {
    /// The knobs as the operator side of an `edge.toml`.
    fn to_toml(&self) -> String {
        let schema = ["paper-default", "one-dof", "six-dof"][self.schema as usize % 3];
        let reorder = 1 + u64::from(self.reorder_capacity % 64);
        let limit = |i: usize| 0.25 * f64::from(1 + u16::from(self.limits[i]));
        let step = |i: usize| 0.01 * f64::from(1 + u16::from(self.steps[i]));
        format!(
            r#"
[gateway]
sample-period-us = 1000
deadline-slack-us = {slack}
stream-timeout-ms = {timeout}
reorder-capacity = {reorder}
score-window = {score}
resync-gap = {resync}
anchor-window = {anchor}
forward-late = {forward_late}
predict-ahead = {predict_ahead}
[services]
operator-in = "f/operator/in"
operator-out = "f/operator/out"
robot-in = "f/robot/in"
robot-out = "f/robot/out"
stats = "f/stats"
[operator]
schema = "{schema}"
[operator.predictor]
kind = "zoh"
[operator.safety]
max-predictions = {max_predictions}
recover-samples = {recover}
variance-limit = {variance}
force-ramp-ms = {force_ramp}
release-ramp-ms = {release_ramp}
position-limit = {pl}
velocity-limit = {vl}
force-limit = {fl}
position-step = {ps}
velocity-step = {vs}
force-step = {fs}
[robot.predictor]
kind = "zoh"
[robot.safety]
max-predictions = 1
recover-samples = 1
variance-limit = 1.0
force-ramp-ms = 1
release-ramp-ms = 1
position-limit = 1.0
velocity-limit = 1.0
force-limit = 1.0
position-step = 1.0
velocity-step = 1.0
force-step = 1.0
"#,
            slack = self.slack_us % 5000,
            timeout = 10 + self.timeout_ms % 2000,
            score = 16 + u64::from(self.score_window),
            resync = reorder + u64::from(self.resync_extra % 2048),
            anchor = 1 + u64::from(self.anchor_window),
            forward_late = self.forward_late,
            predict_ahead = self.predict_ahead,
            max_predictions = 1 + u32::from(self.max_predictions),
            recover = 1 + u32::from(self.recover_samples % 32),
            variance = 0.01 * f64::from(1 + u16::from(self.variance_limit)),
            force_ramp = 1 + u32::from(self.force_ramp_ms),
            release_ramp = 1 + u32::from(self.release_ramp_ms % 64),
            pl = limit(0),
            vl = limit(1),
            fl = limit(2),
            ps = step(0),
            vs = step(1),
            fs = step(2),
        )
    }
}

/// Which sequence number an arrival carries, relative to the producer's
/// counter (one past the highest sent so far).
#[derive(Debug, Arbitrary)]
enum Seq {
    Next,
    Ahead(u8),
    Behind(u8),
    Jump(u64),
}

#[derive(Debug, Arbitrary)]
enum Op {
    /// A sample arrives `dt_us` after the previous step: the producer's
    /// smooth signal, with any flags and source time, and any values
    /// written over it.
    Arrive {
        seq: Seq,
        dt_us: u16,
        flags: Option<u32>,
        source_ns: Option<u64>,
        set: Vec<(u8, f64)>,
    },
    /// The clock moves on by `dt_us` and the direction is polled.
    Tick { dt_us: u32 },
    /// A fresh predictor, fed the replay, is swapped in.
    Reload,
}

/// Drives a [`Direction`] with the operator parameters the resolver makes
/// of fuzzed knobs, a fuzzed predictor (hold, linear, or a scripted one
/// whose outputs may be NaN, infinite, huge or fail), and a fuzzed sequence
/// of arrivals (any sequence number, arrival time, flags, source time and
/// values) and clock ticks, polling before each arrival as the gateway does.
///
/// Asserts, of every published sample: it is published inside a session
/// (after a `SessionStart`, not after a `StreamLost`), the session's first
/// is its start sequence and each next one the previous plus one (so each
/// sequence at most once, in order), except that a late truth forwarded
/// after its substitute (flagged `LATE`) comes once, for a sequence already
/// published in the session; it passes wire validation for the
/// schema; every value is finite and inside its channel's envelope, and
/// within one `max_step` of the previous output; every variance is finite
/// and non-negative. A `StreamLost` names the last sequence published.
pub fn direction(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let (Ok(knobs), Ok(choice)) = (Knobs::arbitrary(&mut u), Choice::arbitrary(&mut u)) else {
        return;
    };
    let Ok(ops) = Vec::<Op>::arbitrary_take_rest(u) else {
        return;
    };
    let Ok(config) = Config::parse(&knobs.to_toml(), Path::new("/nonexistent/fuzz.toml")) else {
        return;
    };
    let params = config.operator.params;
    let channels = params.schema.len();
    let mut checker = Checker::new(&params);
    let mut direction = Direction::new(params.clone(), choice.build(channels));
    let period_ns = params.stream.period_ns;
    let mut now_ns = 0u64;
    let mut counter = 0u64;
    for op in ops {
        match op {
            Op::Arrive {
                seq,
                dt_us,
                flags,
                source_ns,
                set,
            } => {
                now_ns = now_ns.saturating_add(u64::from(dt_us) * 1000);
                let sequence = match seq {
                    Seq::Next => counter,
                    Seq::Ahead(k) => counter.saturating_add(u64::from(k)),
                    Seq::Behind(k) => counter.saturating_sub(u64::from(k)),
                    Seq::Jump(s) => s,
                };
                counter = counter.max(sequence.saturating_add(1));
                let mut values = checker.smooth(sequence);
                for (channel, value) in set {
                    values[channel as usize % channels] = value;
                }
                let mut sample = Sample::real(
                    Side::Operator,
                    sequence,
                    source_ns.unwrap_or(sequence.saturating_mul(period_ns)),
                    &values,
                )
                .expect("at most MAX_CHANNELS values");
                sample.flags = flags.unwrap_or(SampleFlags::REAL.bits());
                direction.poll(now_ns, &mut checker);
                direction.on_sample(now_ns, &sample, &mut checker);
            }
            Op::Tick { dt_us } => {
                now_ns = now_ns.saturating_add(u64::from(dt_us) * 1000);
                direction.poll(now_ns, &mut checker);
            }
            Op::Reload => {
                let replay = direction.replay();
                let mut fresh = choice.build(channels);
                replay.feed(fresh.as_mut());
                drop(direction.swap_predictor(fresh, &replay, now_ns, &mut checker));
            }
        }
    }
}
