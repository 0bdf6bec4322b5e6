//! The simulator's parameters (serde, kebab-case) and their validation.

use serde::{Deserialize, Serialize};

use crate::SimError;

/// Everything the simulator needs besides the task, duration and seed.
/// Every section and field has a default grounded in a Novint Falcon held by a
/// human hand and a light PD-controlled follower; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct SimConfig {
    /// Sample rate of both sides, Hz (the paper: 1000).
    pub rate_hz: f64,
    /// Physics substeps per sample (the integration runs at `rate-hz * substeps`).
    pub substeps: u32,
    /// One-way channel delay in both directions, ms (rounded to a substep).
    pub delay_ms: f64,
    /// The haptic device.
    pub device: DeviceConfig,
    /// The operator's hand and intent.
    pub hand: HandConfig,
    /// The follower robot.
    pub robot: RobotConfig,
    /// The surfaces the robot touches.
    pub environment: EnvironmentConfig,
    /// The robot's force sensor.
    pub sensor: SensorConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            rate_hz: 1000.0,
            substeps: 10,
            delay_ms: 5.0,
            device: DeviceConfig::default(),
            hand: HandConfig::default(),
            robot: RobotConfig::default(),
            environment: EnvironmentConfig::default(),
            sensor: SensorConfig::default(),
        }
    }
}

/// A Falcon-like 3-DOF haptic device.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct DeviceConfig {
    /// Half the edge of the cubic workspace, m (the Falcon: about 0.05).
    pub workspace_half_width_m: f64,
    /// Position resolution, m; reported positions are integer multiples.
    pub quantum_m: f64,
    /// Largest force the device renders, N (the Falcon: about 9).
    pub max_force_n: f64,
    /// Scale from the robot's sensed force to the rendered force.
    pub force_gain: f64,
    /// Cut-off of the first-order filter on the differentiated position, Hz.
    pub velocity_cutoff_hz: f64,
}

impl Default for DeviceConfig {
    fn default() -> Self {
        DeviceConfig {
            workspace_half_width_m: 0.05,
            quantum_m: 1e-5,
            max_force_n: 9.0,
            force_gain: 0.5,
            velocity_cutoff_hz: 50.0,
        }
    }
}

/// The operator: hand impedance, tremor and how hard they press.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct HandConfig {
    /// Effective moving mass of hand and device, kg.
    pub mass_kg: f64,
    /// Stiffness pulling the hand towards the intended trajectory, N/m.
    pub stiffness_n_per_m: f64,
    /// Damping towards the intended velocity, N s/m.
    pub damping_ns_per_m: f64,
    /// RMS displacement of physiological tremor per axis, m.
    pub tremor_rms_m: f64,
    /// Lower end of the tremor band, Hz.
    pub tremor_min_hz: f64,
    /// Upper end of the tremor band, Hz.
    pub tremor_max_hz: f64,
    /// Smallest contact force the operator aims for when pressing or tapping, N.
    pub press_min_n: f64,
    /// Largest contact force the operator aims for, N.
    pub press_max_n: f64,
}

impl Default for HandConfig {
    fn default() -> Self {
        HandConfig {
            mass_kg: 0.3,
            stiffness_n_per_m: 400.0,
            damping_ns_per_m: 30.0,
            tremor_rms_m: 5e-5,
            tremor_min_hz: 8.0,
            tremor_max_hz: 12.0,
            press_min_n: 2.0,
            press_max_n: 4.0,
        }
    }
}

/// The follower robot's end effector and its PD controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Moving mass, kg.
    pub mass_kg: f64,
    /// Viscous damping to ground, N s/m.
    pub damping_ns_per_m: f64,
    /// Proportional gain, N/m.
    pub kp_n_per_m: f64,
    /// Derivative gain on the velocity error, N s/m.
    pub kd_ns_per_m: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            mass_kg: 0.3,
            damping_ns_per_m: 2.0,
            kp_n_per_m: 800.0,
            kd_ns_per_m: 40.0,
        }
    }
}

/// The floor and the wall, at maximum stiffness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct EnvironmentConfig {
    /// Height of the floor (normal `+z`), m.
    pub floor_z_m: f64,
    /// Position of the wall (normal `-y`), m.
    pub wall_y_m: f64,
    /// Contact stiffness, N/m.
    pub stiffness_n_per_m: f64,
    /// Contact damping, N s/m.
    pub damping_ns_per_m: f64,
    /// Coulomb friction coefficient μ.
    pub friction_coefficient: f64,
    /// Sliding speed below which friction grows linearly instead of at full
    /// `μ F_n`, m/s.
    pub stick_velocity_m_per_s: f64,
}

impl Default for EnvironmentConfig {
    fn default() -> Self {
        EnvironmentConfig {
            floor_z_m: -0.02,
            wall_y_m: 0.02,
            stiffness_n_per_m: 20_000.0,
            damping_ns_per_m: 50.0,
            friction_coefficient: 0.3,
            stick_velocity_m_per_s: 1e-3,
        }
    }
}

/// The robot's force sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Standard deviation of the white measurement noise per axis, N.
    pub noise_std_n: f64,
    /// Readings whose magnitude is below this are reported as zero, N (the
    /// deadband teleoperation drivers apply so that sensor noise is not
    /// rendered in free air).
    pub deadband_n: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig {
            noise_std_n: 0.02,
            deadband_n: 0.15,
        }
    }
}

fn check(field: &'static str, value: f64, ok: bool, reason: &'static str) -> Result<(), SimError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(SimError::InvalidParameter {
            field,
            value,
            reason,
        })
    }
}

const POSITIVE: &str = "must be finite and positive";
const NON_NEGATIVE: &str = "must be finite and non-negative";

impl SimConfig {
    /// Parses a TOML document (every field optional).
    pub fn from_toml_str(text: &str) -> Result<Self, SimError> {
        toml::from_str(text).map_err(|source| SimError::Toml {
            origin: "<string>".to_owned(),
            source,
        })
    }

    /// Reads and parses a TOML file.
    pub fn from_toml_path(path: impl AsRef<std::path::Path>) -> Result<Self, SimError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
            path: path.to_owned(),
            source,
        })?;
        toml::from_str(&text).map_err(|source| SimError::Toml {
            origin: path.display().to_string(),
            source,
        })
    }

    /// The physics step, s.
    pub fn dt(&self) -> f64 {
        1.0 / (self.rate_hz * f64::from(self.substeps))
    }

    /// The one-way delay in physics steps.
    pub fn delay_steps(&self) -> u64 {
        (self.delay_ms * 1e-3 / self.dt()).round() as u64
    }

    /// How far beyond a surface the operator aims to press with `force`
    /// newtons at equilibrium: hand (feeling `g F` through the force gain
    /// `g`), PD controller and contact are springs in series,
    /// `d = F (g/K_h + 1/K_p + 1/K_w)`.
    pub fn press_depth(&self, force: f64) -> f64 {
        force
            * (self.device.force_gain / self.hand.stiffness_n_per_m
                + 1.0 / self.robot.kp_n_per_m
                + 1.0 / self.environment.stiffness_n_per_m)
    }

    /// Checks every parameter, including that the integration step resolves
    /// the stiffest oscillator in the loop.
    pub fn validate(&self) -> Result<(), SimError> {
        check("rate-hz", self.rate_hz, self.rate_hz > 0.0, POSITIVE)?;
        if self.substeps == 0 {
            return Err(SimError::InvalidParameter {
                field: "substeps",
                value: 0.0,
                reason: "at least one physics step per sample",
            });
        }
        check(
            "delay-ms",
            self.delay_ms,
            self.delay_ms >= 0.0,
            NON_NEGATIVE,
        )?;
        let d = &self.device;
        check(
            "device.workspace-half-width-m",
            d.workspace_half_width_m,
            d.workspace_half_width_m > 0.0,
            POSITIVE,
        )?;
        check(
            "device.quantum-m",
            d.quantum_m,
            d.quantum_m > 0.0 && d.quantum_m < d.workspace_half_width_m,
            "must be positive and smaller than the workspace",
        )?;
        check(
            "device.max-force-n",
            d.max_force_n,
            d.max_force_n > 0.0,
            POSITIVE,
        )?;
        check(
            "device.force-gain",
            d.force_gain,
            d.force_gain >= 0.0,
            NON_NEGATIVE,
        )?;
        check(
            "device.velocity-cutoff-hz",
            d.velocity_cutoff_hz,
            d.velocity_cutoff_hz > 0.0,
            POSITIVE,
        )?;
        let h = &self.hand;
        check("hand.mass-kg", h.mass_kg, h.mass_kg > 0.0, POSITIVE)?;
        check(
            "hand.stiffness-n-per-m",
            h.stiffness_n_per_m,
            h.stiffness_n_per_m > 0.0,
            POSITIVE,
        )?;
        check(
            "hand.damping-ns-per-m",
            h.damping_ns_per_m,
            h.damping_ns_per_m >= 0.0,
            NON_NEGATIVE,
        )?;
        check(
            "hand.tremor-rms-m",
            h.tremor_rms_m,
            h.tremor_rms_m >= 0.0,
            NON_NEGATIVE,
        )?;
        let nyquist = self.rate_hz / 2.0;
        check(
            "hand.tremor-min-hz",
            h.tremor_min_hz,
            h.tremor_min_hz > 0.0 && h.tremor_min_hz < nyquist,
            "must lie between 0 and the Nyquist frequency",
        )?;
        check(
            "hand.tremor-max-hz",
            h.tremor_max_hz,
            h.tremor_max_hz >= h.tremor_min_hz && h.tremor_max_hz < nyquist,
            "must lie between tremor-min-hz and the Nyquist frequency",
        )?;
        check(
            "hand.press-min-n",
            h.press_min_n,
            h.press_min_n > 0.0,
            POSITIVE,
        )?;
        check(
            "hand.press-max-n",
            h.press_max_n,
            h.press_max_n >= h.press_min_n,
            "must be at least press-min-n",
        )?;
        let r = &self.robot;
        check("robot.mass-kg", r.mass_kg, r.mass_kg > 0.0, POSITIVE)?;
        check(
            "robot.damping-ns-per-m",
            r.damping_ns_per_m,
            r.damping_ns_per_m >= 0.0,
            NON_NEGATIVE,
        )?;
        check(
            "robot.kp-n-per-m",
            r.kp_n_per_m,
            r.kp_n_per_m > 0.0,
            POSITIVE,
        )?;
        check(
            "robot.kd-ns-per-m",
            r.kd_ns_per_m,
            r.kd_ns_per_m >= 0.0,
            NON_NEGATIVE,
        )?;
        let e = &self.environment;
        let half = d.workspace_half_width_m;
        check(
            "environment.floor-z-m",
            e.floor_z_m,
            e.floor_z_m.abs() < half,
            "must lie inside the workspace",
        )?;
        check(
            "environment.wall-y-m",
            e.wall_y_m,
            e.wall_y_m.abs() < half,
            "must lie inside the workspace",
        )?;
        check(
            "environment.stiffness-n-per-m",
            e.stiffness_n_per_m,
            e.stiffness_n_per_m > 0.0,
            POSITIVE,
        )?;
        check(
            "environment.damping-ns-per-m",
            e.damping_ns_per_m,
            e.damping_ns_per_m >= 0.0,
            NON_NEGATIVE,
        )?;
        check(
            "environment.friction-coefficient",
            e.friction_coefficient,
            e.friction_coefficient >= 0.0,
            NON_NEGATIVE,
        )?;
        check(
            "environment.stick-velocity-m-per-s",
            e.stick_velocity_m_per_s,
            e.stick_velocity_m_per_s > 0.0,
            POSITIVE,
        )?;
        let s = &self.sensor;
        check(
            "sensor.noise-std-n",
            s.noise_std_n,
            s.noise_std_n >= 0.0,
            NON_NEGATIVE,
        )?;
        check(
            "sensor.deadband-n",
            s.deadband_n,
            s.deadband_n >= 0.0,
            NON_NEGATIVE,
        )?;

        // Semi-implicit Euler on x'' = -ω² x is stable for ω dt < 2; ask for a
        // margin of two so that the contact transient is resolved, not just bounded.
        let dt = self.dt();
        let omega_robot = ((r.kp_n_per_m + e.stiffness_n_per_m) / r.mass_kg).sqrt();
        let omega_hand = (h.stiffness_n_per_m / h.mass_kg).sqrt();
        let omega = omega_robot.max(omega_hand);
        if omega * dt >= 1.0 {
            return Err(SimError::InvalidParameter {
                field: "substeps",
                value: f64::from(self.substeps),
                reason: "too few physics steps for the stiffness: need ω·dt < 1 with \
                         ω = √((kp + wall stiffness) / robot mass)",
            });
        }
        let c = r.damping_ns_per_m + r.kd_ns_per_m + e.damping_ns_per_m;
        if c / r.mass_kg * dt >= 1.0 {
            return Err(SimError::InvalidParameter {
                field: "substeps",
                value: f64::from(self.substeps),
                reason: "too few physics steps for the damping: need c·dt/m < 1",
            });
        }
        Ok(())
    }
}
