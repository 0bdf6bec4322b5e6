//! The operator's intent: task scripts made of minimum-jerk moves, and
//! physiological tremor.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::Task;
use crate::config::SimConfig;
use crate::plant::Vec3;

/// The normalised minimum-jerk profile `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵` and its
/// derivative `s'(τ) = 30τ²(1 − τ)²`, for `τ ∈ [0, 1]`.
pub(crate) fn min_jerk(tau: f64) -> (f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let t2 = t * t;
    let s = t2 * t * (10.0 - 15.0 * t + 6.0 * t2);
    let ds = 30.0 * t2 * (1.0 - t) * (1.0 - t);
    (s, ds)
}

/// A minimum-jerk move from `from` to `to` over `[start, start + duration)`
/// (a hold when they are equal).
#[derive(Debug, Clone, Copy)]
struct Segment {
    start: f64,
    duration: f64,
    from: Vec3,
    to: Vec3,
}

/// The intended hand trajectory of one task: a contiguous chain of segments.
#[derive(Debug, Clone)]
pub(crate) struct Script {
    segments: Vec<Segment>,
    cursor: usize,
}

impl Script {
    /// Intended position and velocity at time `t`; times must not decrease
    /// between calls (the cursor only moves forward).
    pub(crate) fn at(&mut self, t: f64) -> (Vec3, Vec3) {
        while self.cursor + 1 < self.segments.len()
            && t >= self.segments[self.cursor].start + self.segments[self.cursor].duration
        {
            self.cursor += 1;
        }
        let s = self.segments[self.cursor];
        let (p, dp) = min_jerk((t - s.start) / s.duration);
        let mut x = [0.0; 3];
        let mut v = [0.0; 3];
        for k in 0..3 {
            let d = s.to[k] - s.from[k];
            x[k] = s.from[k] + d * p;
            v[k] = if (0.0..s.duration).contains(&(t - s.start)) {
                d * dp / s.duration
            } else {
                0.0
            };
        }
        (x, v)
    }

    pub(crate) fn start(&self) -> Vec3 {
        self.segments[0].from
    }
}

struct Builder<'a> {
    segments: Vec<Segment>,
    t: f64,
    at: Vec3,
    rng: &'a mut ChaCha8Rng,
}

impl Builder<'_> {
    /// A minimum-jerk move to `to` lasting a uniform draw from `duration`.
    fn move_to(&mut self, to: Vec3, duration: (f64, f64)) {
        let duration = self.uniform(duration.0, duration.1);
        self.segments.push(Segment {
            start: self.t,
            duration,
            from: self.at,
            to,
        });
        self.t += duration;
        self.at = to;
    }

    fn hold(&mut self, duration: (f64, f64)) {
        let at = self.at;
        self.move_to(at, duration);
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.rng.random::<f64>()
    }
}

/// Builds the script of `task` covering at least `seconds`.
pub(crate) fn script(task: Task, config: &SimConfig, seconds: f64, rng: &mut ChaCha8Rng) -> Script {
    let env = &config.environment;
    let (floor, wall) = (env.floor_z_m, env.wall_y_m);
    let home = [0.0, wall - 0.02, floor + 0.02];
    let mut b = Builder {
        segments: Vec::new(),
        t: 0.0,
        at: home,
        rng,
    };
    let press = |b: &mut Builder<'_>| {
        let f = b.uniform(config.hand.press_min_n, config.hand.press_max_n);
        config.press_depth(f)
    };
    b.hold((0.3, 0.3));
    // A little beyond the end so that the last sample still sees a moving script.
    let end = seconds + 1.0;
    match task {
        Task::DragMaxStiffnessY => {
            while b.t < end {
                let x0 = b.uniform(-0.03, 0.03);
                let z0 = b.uniform(floor + 0.01, floor + 0.04);
                b.move_to([x0, wall - 0.006, z0], (0.5, 0.8));
                let depth = press(&mut b);
                b.move_to([x0, wall + depth, z0], (0.3, 0.5));
                b.hold((0.1, 0.3));
                let strokes = 3 + (b.uniform(0.0, 4.0) as usize);
                let mut x = x0;
                for _ in 0..strokes {
                    let amplitude = b.uniform(0.02, 0.035);
                    x = if x > 0.0 { -amplitude } else { amplitude };
                    let z = (z0 + b.uniform(-0.008, 0.008)).max(floor + 0.008);
                    let depth = press(&mut b);
                    b.move_to([x, wall + depth, z], (0.9, 1.6));
                    b.hold((0.0, 0.15));
                }
                let at = b.at;
                b.move_to([at[0], wall - 0.008, at[2]], (0.3, 0.5));
                b.hold((0.1, 0.4));
            }
        }
        Task::HorizontalMovementFast | Task::HorizontalMovementSlow => {
            let (lo, hi, rest) = if task == Task::HorizontalMovementFast {
                (0.25, 0.5, 0.1)
            } else {
                (1.0, 2.0, 0.4)
            };
            let z0 = floor + 0.02;
            while b.t < end {
                let x = b.uniform(-0.035, 0.035);
                let y = b.uniform(-0.035, wall - 0.015);
                let z = z0 + b.uniform(-0.003, 0.003);
                b.move_to([x, y, z], (lo, hi));
                b.hold((0.0, rest));
            }
        }
        Task::TapAndHoldMaxStiffnessZFast | Task::TapAndHoldMaxStiffnessZSlow => {
            let fast = task == Task::TapAndHoldMaxStiffnessZFast;
            let (travel, descend, hold, pause) = if fast {
                ((0.25, 0.4), (0.2, 0.3), (0.4, 0.8), (0.15, 0.35))
            } else {
                ((0.5, 0.8), (0.7, 1.0), (1.5, 2.5), (0.4, 0.9))
            };
            while b.t < end {
                let x = b.uniform(-0.03, 0.03);
                let y = b.uniform(-0.03, wall - 0.015);
                let above = floor + b.uniform(0.008, 0.015);
                b.move_to([x, y, above], travel);
                let depth = press(&mut b);
                b.move_to([x, y, floor - depth], descend);
                b.hold(hold);
                b.move_to([x, y, above], descend);
                b.hold(pause);
            }
        }
        Task::TappingMaxStiffnessYZ => {
            let mut on_wall = true;
            while b.t < end {
                let taps = 2 + (b.uniform(0.0, 3.0) as usize);
                let (x, other) = (b.uniform(-0.03, 0.03), b.uniform(0.0, 1.0));
                for _ in 0..taps {
                    let depth = press(&mut b);
                    let x = x + b.uniform(-0.004, 0.004);
                    let (hover, contact) = if on_wall {
                        let z = floor + 0.012 + 0.02 * other;
                        let gap = b.uniform(0.006, 0.012);
                        ([x, wall - gap, z], [x, wall + depth, z])
                    } else {
                        let y = wall - 0.014 - 0.02 * other;
                        let gap = b.uniform(0.006, 0.012);
                        ([x, y, floor + gap], [x, y, floor - depth])
                    };
                    b.move_to(hover, (0.2, 0.35));
                    b.move_to(contact, (0.1, 0.16));
                    b.move_to(hover, (0.12, 0.2));
                    b.hold((0.05, 0.2));
                }
                on_wall = !on_wall;
            }
        }
        Task::TappingMaxStiffnessZ => {
            let (mut x, mut y) = (0.0, wall - 0.025);
            while b.t < end {
                x = (x + b.uniform(-0.006, 0.006)).clamp(-0.03, 0.03);
                y = (y + b.uniform(-0.006, 0.006)).clamp(-0.03, wall - 0.012);
                let hover = [x, y, floor + b.uniform(0.006, 0.012)];
                let depth = press(&mut b);
                b.move_to(hover, (0.12, 0.25));
                b.move_to([x, y, floor - depth], (0.1, 0.16));
                b.move_to(hover, (0.12, 0.2));
                b.hold((0.05, 0.25));
            }
        }
    }
    Script {
        segments: b.segments,
        cursor: 0,
    }
}

/// Physiological tremor on one axis: white noise through a two-pole
/// resonator at `f0` with bandwidth `bw`,
/// `y_n = 2 r cos(ω) y_{n-1} − r² y_{n-2} + e_n`, `ω = 2π f0 / rate`,
/// `r = exp(−π bw / rate)`, with the innovation scaled so that the stationary
/// RMS of `y` is the configured amplitude.
#[derive(Debug, Clone)]
pub(crate) struct Tremor {
    a1: f64,
    a2: f64,
    innovation: f64,
    state: [[f64; 2]; 3],
}

impl Tremor {
    const BANDWIDTH_HZ: f64 = 2.0;

    pub(crate) fn new(rms: f64, f0: f64, rate: f64) -> Self {
        let omega = 2.0 * std::f64::consts::PI * f0 / rate;
        let r = (-std::f64::consts::PI * Self::BANDWIDTH_HZ / rate).exp();
        let a1 = 2.0 * r * omega.cos();
        let a2 = -r * r;
        // Stationary variance of an AR(2) process per unit innovation variance.
        let gain = (1.0 - a2) / ((1.0 + a2) * ((1.0 - a2).powi(2) - a1 * a1));
        Tremor {
            a1,
            a2,
            innovation: rms / gain.sqrt(),
            state: [[0.0; 2]; 3],
        }
    }

    /// Starts in a draw from the stationary distribution so that the tremor
    /// is at full amplitude from the first sample.
    pub(crate) fn warm_up(&mut self, rng: &mut ChaCha8Rng, rate: f64) {
        for _ in 0..(2.0 * rate) as usize {
            self.next(rng);
        }
    }

    pub(crate) fn next(&mut self, rng: &mut ChaCha8Rng) -> Vec3 {
        let mut out = [0.0; 3];
        for (k, s) in self.state.iter_mut().enumerate() {
            let e: f64 = StandardNormal.sample(rng);
            let y = self.a1 * s[0] + self.a2 * s[1] + self.innovation * e;
            s[1] = s[0];
            s[0] = y;
            out[k] = y;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    #[test]
    fn min_jerk_starts_and_ends_at_rest_and_is_symmetric() {
        assert_eq!(min_jerk(0.0), (0.0, 0.0));
        assert_eq!(min_jerk(1.0), (1.0, 0.0));
        let (half, peak) = min_jerk(0.5);
        assert!((half - 0.5).abs() < 1e-15);
        // Peak speed of a minimum-jerk move: 15/8 of the mean.
        assert!((peak - 1.875).abs() < 1e-15);
        for i in 1..100 {
            let tau = f64::from(i) / 100.0;
            let (s, ds) = min_jerk(tau);
            let (s_mirror, ds_mirror) = min_jerk(1.0 - tau);
            assert!((s + s_mirror - 1.0).abs() < 1e-12);
            assert!((ds - ds_mirror).abs() < 1e-12);
            // The derivative is the derivative (central difference, O(h²)).
            let h = 1e-5;
            let numeric = (min_jerk(tau + h).0 - min_jerk(tau - h).0) / (2.0 * h);
            assert!((numeric - ds).abs() < 1e-8);
        }
    }

    #[test]
    fn a_script_is_continuous_and_follows_its_velocity() {
        let config = SimConfig::default();
        for task in Task::ALL {
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let mut s = script(task, &config, 20.0, &mut rng);
            let dt = 1e-4;
            let (mut x_prev, mut v_prev) = s.at(0.0);
            for i in 1..200_000 {
                let (x, v) = s.at(f64::from(i) * dt);
                for k in 0..3 {
                    let mean_v = 0.5 * (v[k] + v_prev[k]);
                    assert!(
                        ((x[k] - x_prev[k]) / dt - mean_v).abs() < 1e-3,
                        "{task} at step {i}"
                    );
                    assert!(x[k].abs() < 0.045, "{task}: intent leaves the workspace");
                }
                (x_prev, v_prev) = (x, v);
            }
        }
    }

    #[test]
    fn tremor_has_the_configured_rms_and_frequency() {
        let (rms, f0, rate) = (5e-5, 10.0, 1000.0);
        let mut tremor = Tremor::new(rms, f0, rate);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        tremor.warm_up(&mut rng, rate);
        let n = 200_000;
        let y: Vec<f64> = (0..n).map(|_| tremor.next(&mut rng)[0]).collect();
        let got = (y.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        // The process is correlated over ~1/(π·2 Hz) = 0.16 s = 160 samples,
        // so about n/160 independent blocks: a few per cent of spread.
        assert!((got / rms - 1.0).abs() < 0.1, "rms {got} vs {rms}");
        // Zero crossings of a narrow-band process: 2 f0 per second.
        let crossings = y.windows(2).filter(|w| w[0] * w[1] < 0.0).count();
        let freq = crossings as f64 / 2.0 / (n as f64 / rate);
        assert!((freq - f0).abs() < 1.0, "frequency {freq} vs {f0}");
    }
}
