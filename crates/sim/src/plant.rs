//! The physical parts: the stiff environment the robot touches, the robot
//! under PD control, and the operator's hand on the haptic device.

use crate::config::{EnvironmentConfig, HandConfig, RobotConfig};

/// A 3-vector, SI units.
pub(crate) type Vec3 = [f64; 3];

pub(crate) fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// Which rigid surfaces a point penetrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Touch {
    /// Below the floor (`z < floor-z-m`).
    pub floor: bool,
    /// Beyond the wall (`y > wall-y-m`).
    pub wall: bool,
}

impl Touch {
    /// Whether any surface is penetrated.
    pub fn any(self) -> bool {
        self.floor || self.wall
    }
}

/// A half-space `n · x ≥ c` of free space, bounded by a stiff surface.
#[derive(Debug, Clone, Copy)]
struct Surface {
    normal: Vec3,
    offset: f64,
}

/// The floor (normal `+z`) and the wall (normal `-y`), both at the same
/// "maximum" stiffness, damping and friction.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Environment {
    floor: Surface,
    wall: Surface,
    stiffness: f64,
    damping: f64,
    friction: f64,
    stick_velocity: f64,
}

impl Environment {
    pub(crate) fn new(c: &EnvironmentConfig) -> Self {
        Environment {
            floor: Surface {
                normal: [0.0, 0.0, 1.0],
                offset: c.floor_z_m,
            },
            wall: Surface {
                normal: [0.0, -1.0, 0.0],
                offset: -c.wall_y_m,
            },
            stiffness: c.stiffness_n_per_m,
            damping: c.damping_ns_per_m,
            friction: c.friction_coefficient,
            stick_velocity: c.stick_velocity_m_per_s,
        }
    }

    /// The force the environment exerts on a point at `x` moving at `v`, and
    /// which surfaces it penetrates.
    pub(crate) fn contact(&self, x: Vec3, v: Vec3) -> (Vec3, Touch) {
        let mut force = [0.0; 3];
        let mut touch = Touch::default();
        for (surface, flag) in [(self.floor, &mut touch.floor), (self.wall, &mut touch.wall)] {
            let n = surface.normal;
            let depth = surface.offset - dot(n, x);
            if depth <= 0.0 {
                continue;
            }
            *flag = true;
            let vn = dot(n, v);
            // Spring–damper along the normal, clipped at zero: a surface pushes,
            // it never pulls (the damper alone would pull during separation).
            let fn_ = (self.stiffness * depth - self.damping * vn).max(0.0);
            let vt = [v[0] - vn * n[0], v[1] - vn * n[1], v[2] - vn * n[2]];
            let speed = norm(vt);
            // Coulomb friction μ F_n opposing the sliding direction, linear
            // below the stick velocity so that it vanishes at rest instead of
            // chattering between ± μ F_n.
            let scale = self.friction * fn_ / speed.max(self.stick_velocity);
            for k in 0..3 {
                force[k] += fn_ * n[k] - scale * vt[k];
            }
        }
        (force, touch)
    }
}

/// The follower: a point mass with viscous damping, driven by a PD
/// controller towards the (delayed) command and pushed by the environment.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Robot {
    pub(crate) x: Vec3,
    pub(crate) v: Vec3,
    mass: f64,
    damping: f64,
    kp: f64,
    kd: f64,
}

impl Robot {
    pub(crate) fn new(c: &RobotConfig, x: Vec3) -> Self {
        Robot {
            x,
            v: [0.0; 3],
            mass: c.mass_kg,
            damping: c.damping_ns_per_m,
            kp: c.kp_n_per_m,
            kd: c.kd_ns_per_m,
        }
    }

    /// One semi-implicit Euler step: velocity from the current forces, then
    /// position from the new velocity.
    pub(crate) fn step(&mut self, env: &Environment, command: (Vec3, Vec3), dt: f64) {
        let (f_env, _) = env.contact(self.x, self.v);
        for (k, f) in f_env.iter().enumerate() {
            let control =
                self.kp * (command.0[k] - self.x[k]) + self.kd * (command.1[k] - self.v[k]);
            let a = (control - self.damping * self.v[k] + f) / self.mass;
            self.v[k] += a * dt;
            self.x[k] += self.v[k] * dt;
        }
    }
}

/// The operator's hand holding the device: a mass–spring–damper pulled
/// towards the intended trajectory (plus tremor) and pushed by the rendered
/// force, inside the device's mechanical workspace.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hand {
    pub(crate) x: Vec3,
    pub(crate) v: Vec3,
    mass: f64,
    stiffness: f64,
    damping: f64,
    limit: f64,
}

impl Hand {
    pub(crate) fn new(c: &HandConfig, limit: f64, x: Vec3) -> Self {
        Hand {
            x,
            v: [0.0; 3],
            mass: c.mass_kg,
            stiffness: c.stiffness_n_per_m,
            damping: c.damping_ns_per_m,
            limit,
        }
    }

    pub(crate) fn step(&mut self, target: (Vec3, Vec3), rendered: Vec3, dt: f64) {
        for (k, f) in rendered.iter().enumerate() {
            let pull = self.stiffness * (target.0[k] - self.x[k])
                + self.damping * (target.1[k] - self.v[k]);
            self.v[k] += (pull + f) / self.mass * dt;
            self.x[k] += self.v[k] * dt;
            // The device's mechanical stops: an inelastic end of travel.
            if self.x[k].abs() > self.limit {
                self.x[k] = self.x[k].clamp(-self.limit, self.limit);
                if self.v[k] * self.x[k] > 0.0 {
                    self.v[k] = 0.0;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn env() -> Environment {
        Environment::new(&EnvironmentConfig::default())
    }

    proptest! {
        #[test]
        fn a_surface_pushes_and_never_pulls(
            x in prop::array::uniform3(-0.05..0.05f64),
            v in prop::array::uniform3(-1.0..1.0f64),
        ) {
            let c = EnvironmentConfig::default();
            let (f, touch) = env().contact(x, v);
            prop_assert_eq!(touch.floor, x[2] < c.floor_z_m);
            prop_assert_eq!(touch.wall, x[1] > c.wall_y_m);
            if !touch.any() {
                prop_assert_eq!(f, [0.0; 3]);
            }
            if touch.floor && !touch.wall {
                prop_assert!(f[2] >= 0.0);
            }
            if touch.wall && !touch.floor {
                prop_assert!(f[1] <= 0.0);
            }
            // Friction only ever removes energy from the sliding motion.
            if touch.any() {
                let tangential_power = match (touch.floor, touch.wall) {
                    (true, false) => f[0] * v[0] + f[1] * v[1],
                    (false, true) => f[0] * v[0] + f[2] * v[2],
                    _ => 0.0,
                };
                prop_assert!(tangential_power <= 1e-12);
            }
        }
    }

    #[test]
    fn a_resting_penetration_gives_the_spring_force() {
        let c = EnvironmentConfig::default();
        let depth = 1e-4;
        // The depth is a difference of two coordinates: rounding of order
        // eps · |coordinate|, times the stiffness.
        let tol = |x: f64| 4.0 * f64::EPSILON * x.abs() * c.stiffness_n_per_m;
        let (f, _) = env().contact([0.0, 0.0, c.floor_z_m - depth], [0.0; 3]);
        assert_eq!((f[0], f[1]), (0.0, 0.0));
        assert!((f[2] - c.stiffness_n_per_m * depth).abs() <= tol(c.floor_z_m));
        let (f, _) = env().contact([0.0, c.wall_y_m + depth, 0.0], [0.0; 3]);
        assert_eq!((f[0], f[2]), (0.0, 0.0));
        assert!((f[1] + c.stiffness_n_per_m * depth).abs() <= tol(c.wall_y_m));
    }

    #[test]
    fn the_pd_robot_settles_on_its_command_in_free_air() {
        let mut robot = Robot::new(&RobotConfig::default(), [0.0; 3]);
        let target = [0.01, -0.005, 0.002];
        for _ in 0..20_000 {
            robot.step(&env(), (target, [0.0; 3]), 1e-4);
        }
        for (k, t) in target.iter().enumerate() {
            assert!((robot.x[k] - t).abs() < 1e-9);
            assert!(robot.v[k].abs() < 1e-7);
        }
    }
}
