//! tactile-sim: synthetic data for the haptic teleoperation loop — a
//! bilateral teleoperation simulator, a network-impairment model of the link
//! between the two sides, and the paper's Client/Server CSV files written
//! with a clock offset and jittered stamps.
//!
//! # The bilateral simulator
//! [`simulate`] runs one of the paper's seven [`Task`]s: a scripted operator
//! intent `x_d(t)` (minimum-jerk moves, `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`) plus
//! physiological tremor drives a hand impedance holding a Falcon-like device,
//! `m_h ẍ_h = K_h (x_d + ξ − x_h) + B_h (ẋ_d + ξ̇ − ẋ_h) + F_render`; the
//! quantised device position travels with one-way delay `D` to a PD robot,
//! `m_r ẍ_r = K_p (p_c − x_r) + K_d (v_c − ẋ_r) − b_r ẋ_r + F_env`, which
//! touches a floor and a wall (spring–damper contact with Coulomb friction,
//! `F_n = max(0, K_w δ − B_w n·ẋ)`); the sensed force travels back and is
//! rendered. Both sides are sampled every `T = 1 / rate` with `substeps`
//! semi-implicit Euler steps in between, and emitted as a
//! [`tactile_signal::TracePair`] in the paper's 9-channel schema. The full
//! model, with every parameter, is on [`simulate`]; the parameters are
//! [`SimConfig`].
//!
//! # The impaired link
//! An [`Impairment`] decides per sample, reproducibly from a seed, whether it
//! is lost (Bernoulli, or a Gilbert–Elliott chain started in its stationary
//! distribution `π_B = p / (p + r)`), its delay (a base plus normal or
//! Lomax jitter), whether it is held back (reordering) and whether a second
//! copy arrives (duplication): a [`Fate`]. Against a latency budget a fate is
//! [`Timeliness::OnTime`], `Late` or `Lost`. [`Link`] decides live, sample by
//! sample; [`Schedule`] holds a whole stream's fates. The model and its
//! closed forms (loss rate, mean burst length) are on [`Impairment`].
//!
//! # Recorded-looking files
//! [`write_jittered_client_server`] writes a pair as the paper's Client and
//! Server CSV files (through [`tactile_signal::write_paper_csv`]) with the
//! server on its own clock and `N(0, sd²)` noise on every stamp
//! ([`StampJitter`]), for exercising the importer's clock alignment.
//!
//! Every random stream is a seeded ChaCha8 stream, consumed in time order:
//! a shorter run is a prefix of a longer one with the same seed.
//!
//! # Example
//! ```
//! use tactile_sim::{ImpairmentConfig, SimConfig, Task, Timeliness, simulate};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let sim = simulate(Task::TappingMaxStiffnessZ, &SimConfig::default(), 1.0, 7)?;
//! assert_eq!(sim.len(), 1000);
//! assert!(sim.robot_row(500)[8] >= 0.0); // the floor pushes up, never down
//!
//! let link = ImpairmentConfig::from_toml_str("loss = { model = \"bernoulli\", probability = 0.1 }")?
//!     .validate()?;
//! let counts = link.schedule(sim.len(), 1_000_000, 42)?.counts(3_000_000);
//! assert_eq!(counts.on_time + counts.late + counts.lost, sim.len());
//! assert_eq!(counts.late, 0); // no delay configured
//! let first = link.link(42).transmit();
//! assert_ne!(first.timeliness(3_000_000), Timeliness::Late);
//! # Ok(())
//! # }
//! ```
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod config;
mod error;
mod impairment;
mod operator;
mod paper_csv;
mod plant;
mod simulate;
mod task;

pub use config::{
    DeviceConfig, EnvironmentConfig, HandConfig, RobotConfig, SensorConfig, SimConfig,
};
pub use error::SimError;
pub use impairment::{
    DelayConfig, Delivery, DuplicateConfig, Fate, Impairment, ImpairmentConfig, ImpairmentError,
    JitterConfig, Link, LossConfig, ReorderConfig, Schedule, Timeliness, TimelinessCounts,
};
pub use paper_csv::{
    PaperCsvOptions, StampJitter, write_jittered_client_server, write_jittered_paper_csv,
};
pub use plant::Touch;
pub use simulate::{GroundTruth, SIM_CHANNELS, Simulation, simulate};
pub use task::Task;
