//! Network impairments: a lossy, jittery, reordering, duplicating link.
//! The model and its mathematics are documented on [`Impairment`].

mod config;
mod error;
mod link;
mod model;
mod schedule;

pub use config::{
    DelayConfig, DuplicateConfig, ImpairmentConfig, JitterConfig, LossConfig, ReorderConfig,
};
pub use error::ImpairmentError;
pub use link::{Fate, Link, Timeliness};
pub use model::Impairment;
pub use schedule::{Delivery, Schedule, TimelinessCounts};
