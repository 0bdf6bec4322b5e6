//! The closed loop: both sides sampled, the physics stepped between samples.

use std::collections::VecDeque;

use rand::RngExt;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use tactile_signal::{Schema, Side, Trace, TracePair};

use crate::config::SimConfig;
use crate::operator::{self, Tremor};
use crate::plant::{Environment, Hand, Robot, Touch, Vec3, norm};
use crate::{SimError, Task};

/// What the sensors do not show: the intended trajectory and the true
/// contact, per sample.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GroundTruth {
    /// The operator's intended position `x_d(t_n)` (without tremor), m.
    pub intent: Vec<Vec3>,
    /// The noise-free contact force on the robot, N.
    pub contact_force: Vec<Vec3>,
    /// Which surfaces the robot penetrates.
    pub touch: Vec<Touch>,
}

/// Both sides of one simulated task as a [`TracePair`] in the paper's
/// default schema ([`Schema::paper_default`], `p_x p_y p_z v_x v_y v_z f_x
/// f_y f_z`, SI units), both starting at `t0_ns = 0`, plus the ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// The task.
    pub task: Task,
    /// The seed it was drawn from.
    pub seed: u64,
    /// The configuration used.
    pub config: SimConfig,
    /// Operator rows (device position, velocity, rendered force) and robot
    /// rows (robot position, velocity, sensed force).
    pub pair: TracePair,
    /// The hidden state behind the rows.
    pub truth: GroundTruth,
}

/// Channels per side in the simulator's output (the paper's default schema).
pub const SIM_CHANNELS: usize = 9;

impl Simulation {
    /// Number of samples per side.
    pub fn len(&self) -> usize {
        self.pair.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.pair.is_empty()
    }

    /// Operator sample `n` (panics if out of range, like slice indexing).
    pub fn operator_row(&self, n: usize) -> &[f64] {
        self.pair.operator.row(n)
    }

    /// Robot sample `n` (panics if out of range, like slice indexing).
    pub fn robot_row(&self, n: usize) -> &[f64] {
        self.pair.robot.row(n)
    }

    /// The trace pair, dropping the ground truth.
    pub fn into_pair(self) -> TracePair {
        self.pair
    }

    /// The one-way delay in whole samples (rounded).
    pub fn delay_samples(&self) -> usize {
        (self.config.delay_ms * 1e-3 * self.config.rate_hz).round() as usize
    }
}

fn quantise(x: f64, q: f64, limit: f64) -> f64 {
    // The stops are a whole number of quanta from the centre, so a reported
    // position never exceeds the workspace.
    let max_steps = (limit / q).floor();
    (x / q).round().clamp(-max_steps, max_steps) * q
}

/// Simulates `seconds` of `task` (`round(seconds × rate)` samples per side)
/// with randomness drawn from `seed`.
///
#[doc = include_str!("model.md")]
pub fn simulate(
    task: Task,
    config: &SimConfig,
    seconds: f64,
    seed: u64,
) -> Result<Simulation, SimError> {
    config.validate()?;
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(SimError::InvalidDuration { seconds });
    }
    let n = (seconds * config.rate_hz).round() as usize;
    let stream = |k: u64| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(k);
        rng
    };
    let (mut script_rng, mut tremor_rng, mut noise_rng) = (stream(0), stream(1), stream(2));

    let period = 1.0 / config.rate_hz;
    let substeps = config.substeps as usize;
    let dt = config.dt();
    let delay = config.delay_steps() as usize;
    let device = &config.device;
    let limit = device.workspace_half_width_m;
    let q = device.quantum_m;
    let alpha = (-2.0 * std::f64::consts::PI * device.velocity_cutoff_hz * period).exp();

    let mut script = operator::script(task, config, seconds, &mut script_rng);
    let hand_cfg = &config.hand;
    let f0 = hand_cfg.tremor_min_hz
        + (hand_cfg.tremor_max_hz - hand_cfg.tremor_min_hz) * tremor_rng.random::<f64>();
    let mut tremor = Tremor::new(hand_cfg.tremor_rms_m, f0, config.rate_hz);
    tremor.warm_up(&mut tremor_rng, config.rate_hz);

    let env = Environment::new(&config.environment);
    let start = script.start();
    let mut hand = Hand::new(hand_cfg, limit, start);
    let mut robot = Robot::new(&config.robot, start);

    // In-flight messages, tagged with the physics step at which they arrive.
    let mut forward: VecDeque<(usize, Vec3, Vec3)> = VecDeque::new();
    let mut backward: VecDeque<(usize, Vec3)> = VecDeque::new();
    let mut command = (start.map(|x| quantise(x, q, limit)), [0.0; 3]);
    let mut received_force = [0.0; 3];
    let mut previous_p = command.0;
    let mut v_est = [0.0; 3];
    // Tremor samples at t_i and t_{i+1}; linear in between, so that the hand
    // follows its velocity too and the tremor is not damped away.
    let mut xi = tremor.next(&mut tremor_rng);
    let mut xi_next = tremor.next(&mut tremor_rng);

    let mut operator_rows = Vec::with_capacity(n * SIM_CHANNELS);
    let mut robot_rows = Vec::with_capacity(n * SIM_CHANNELS);
    let mut truth = GroundTruth {
        intent: Vec::with_capacity(n),
        contact_force: Vec::with_capacity(n),
        touch: Vec::with_capacity(n),
    };
    let render = |f: Vec3| {
        let g = f.map(|c| c * device.force_gain);
        let m = norm(g);
        if m > device.max_force_n {
            g.map(|c| c * device.max_force_n / m)
        } else {
            g
        }
    };

    for i in 0..n {
        let step0 = i * substeps;
        let t = i as f64 * period;

        // Both sides sample at t_i; the robot's sample is sent first so that
        // with zero delay the operator renders it from t_i on.
        let (f_env, touch) = env.contact(robot.x, robot.v);
        let mut sensed = f_env;
        if config.sensor.noise_std_n > 0.0 {
            for s in &mut sensed {
                let e: f64 = StandardNormal.sample(&mut noise_rng);
                *s += config.sensor.noise_std_n * e;
            }
        }
        if norm(sensed) < config.sensor.deadband_n {
            sensed = [0.0; 3];
        }
        robot_rows.extend_from_slice(&robot.x);
        robot_rows.extend_from_slice(&robot.v);
        robot_rows.extend_from_slice(&sensed);
        let (intent, _) = script.at(t);
        truth.intent.push(intent);
        truth.contact_force.push(f_env);
        truth.touch.push(touch);
        backward.push_back((step0 + delay, sensed));

        while let Some(&(arrival, f)) = backward.front() {
            if arrival > step0 {
                break;
            }
            received_force = f;
            backward.pop_front();
        }
        let p = hand.x.map(|x| quantise(x, q, limit));
        if i > 0 {
            for k in 0..3 {
                v_est[k] = alpha * v_est[k] + (1.0 - alpha) * (p[k] - previous_p[k]) / period;
            }
        }
        previous_p = p;
        operator_rows.extend_from_slice(&p);
        operator_rows.extend_from_slice(&v_est);
        operator_rows.extend_from_slice(&render(received_force));
        forward.push_back((step0 + delay, p, v_est));

        for k in 0..substeps {
            let step = step0 + k;
            while let Some(&(arrival, p, v)) = forward.front() {
                if arrival > step {
                    break;
                }
                command = (p, v);
                forward.pop_front();
            }
            while let Some(&(arrival, f)) = backward.front() {
                if arrival > step {
                    break;
                }
                received_force = f;
                backward.pop_front();
            }
            let ts = t + k as f64 * dt;
            let (xd, vd) = script.at(ts);
            let w = k as f64 / substeps as f64;
            let mut target = (xd, vd);
            for a in 0..3 {
                target.0[a] += xi[a] + w * (xi_next[a] - xi[a]);
                target.1[a] += (xi_next[a] - xi[a]) / period;
            }
            hand.step(target, render(received_force), dt);
            robot.step(&env, command, dt);
        }
        xi = xi_next;
        xi_next = tremor.next(&mut tremor_rng);

        let bad = |v: Vec3| v.iter().any(|c| !c.is_finite() || c.abs() > 1.0);
        if bad(robot.x) || bad(hand.x) {
            return Err(SimError::Unstable { task, time_s: t });
        }
    }
    let trace = |side, rows| Trace::new(Schema::paper_default(side), config.rate_hz, 0, rows);
    let pair = TracePair::new(
        trace(Side::Operator, operator_rows)?,
        trace(Side::Robot, robot_rows)?,
    )?;
    Ok(Simulation {
        task,
        seed,
        config: *config,
        pair,
        truth,
    })
}
