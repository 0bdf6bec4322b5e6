//! tactile-signal: the channel schema, the wire sample, traces and their
//! importers, supervised windows, metrics, network impairments and a bilateral
//! teleoperation simulator.
//!
//! (Crate overview to be written by the signal-core owner.)
#![deny(missing_docs)]

// ---- signal-core owns the modules and re-exports below ----
mod formats;
mod schema;
mod trace;
mod wire;

pub use formats::{
    ClientServerOptions, ClockAlignment, DelimitedOptions, Delimiter, FormatError, PaperCsvOptions,
    TimeUnit, read_client_server, read_delimited, read_iotactilesim, read_npy, write_client_server,
    write_delimited, write_npy, write_paper_csv,
};
pub use schema::{Axis, Channel, ChannelKind, Schema, SchemaError, Side, split_qualified};
pub use trace::{Trace, TraceError, TracePair};
pub use wire::{
    MAX_CHANNELS, PredictorId, Reject, RejectReason, SAMPLE_LAYOUT, SAMPLE_SIZE, SAMPLE_TYPE_NAME,
    Sample, SampleFlags, WIRE_VERSION, WireError,
};

// ---- signal-sim owns the modules and re-exports below ----
mod impairment;
mod sim;

pub use impairment::{
    DelayConfig, Delivery, DuplicateConfig, Fate, Impairment, ImpairmentConfig, ImpairmentError,
    JitterConfig, Link, LossConfig, ReorderConfig, Schedule, Timeliness, TimelinessCounts,
};
pub use sim::{
    DeviceConfig, EnvironmentConfig, GroundTruth, HandConfig, RobotConfig, SIM_CHANNELS,
    SensorConfig, SimConfig, SimError, Simulation, Task, Touch, simulate,
};
