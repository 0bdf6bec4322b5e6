//! tactile-signal: the channel schema, the wire sample, traces and their
//! importers, supervised windows, metrics, network impairments and a bilateral
//! teleoperation simulator.
//!
//! (Crate overview to be written by the signal-core owner.)
#![deny(missing_docs)]

// ---- signal-core owns the modules and re-exports below ----
mod formats;
mod metrics;
mod recording;
mod schema;
mod trace;
mod windows;
mod wire;

pub use formats::{
    ClientServerOptions, ClockAlignment, DelimitedOptions, Delimiter, FormatError, PaperCsvOptions,
    TimeUnit, read_client_server, read_delimited, read_iotactilesim, read_npy, write_client_server,
    write_delimited, write_npy, write_paper_csv,
};
pub use metrics::{
    ACC_RANGE_SHARE, ACC_REL_EPSILON, ACC_REL_THRESHOLD, ChannelStats, Evaluator, Metrics,
    MetricsError, MetricsReport, Z_95, evaluate,
};
pub use recording::{
    EVENTS_TOPIC, JSON_ENCODING, Recorded, Recorder, RecorderOptions, Recording,
    RecordingCompression, RecordingError, RotatingRecorder, RotationPolicy, SAMPLE_ENCODING,
    SAMPLE_SCHEMA_ENCODING, STATS_TOPIC, SampleTopic, read_recording,
};
pub use schema::{Axis, Channel, ChannelKind, Schema, SchemaError, Side, split_qualified};
pub use trace::{Trace, TraceError, TracePair};
pub use windows::{
    Normalisation, Split, SplitFractions, SupervisedData, WindowError, WindowSpec, Windows, windows,
};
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
