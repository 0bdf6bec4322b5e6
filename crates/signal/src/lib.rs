//! tactile-signal: the channel schema, the wire sample, traces and their
//! importers, the MCAP recording layout, supervised windows and metrics —
//! the vocabulary shared by the gateway, the peers, the simulator
//! (`tactile-sim`) and the Python wheel.
//!
//! Each side of a haptic teleoperation loop (the operator `H`, the robot `R`)
//! emits one sample per millisecond. With the paper's default [`Schema`] a
//! sample is `s(n) = [p_x, p_y, p_z, v_x, v_y, v_z, f_x, f_y, f_z]`
//! (position, velocity, force); [`Schema::one_dof`] and [`Schema::six_dof`]
//! describe other devices, and any schema loads from TOML
//! ([`Schema::from_toml_str`]). Channels are named `operator.p_x`, `robot.f_z`
//! across crates ([`Schema::qualified_name`]).
//!
//! # The wire sample
//! [`Sample`] is the one `#[repr(C)]` message type (288 bytes, alignment 8;
//! the table is on [`Sample`] and in [`SAMPLE_LAYOUT`]): version, side,
//! predictor, flags, channel count, sequence, source time in ns, then
//! `values[16]` and `variance[16]`. With the Cargo feature `ipc` it derives
//! iceoryx2's `ZeroCopySend` with type name [`SAMPLE_TYPE_NAME`].
//! [`Sample::validate`] rejects, in order, a wrong version, side, undefined
//! flags, unknown predictor, wrong channel count, a non-finite value, a value
//! with `|x| > limit`, and a negative or non-finite variance; each
//! [`RejectReason`] has a stable [`code`](RejectReason::code) and label.
//!
//! # Traces and files
//! A [`Trace`] is `n × C` values, row-major, row `i` at
//! `t0_ns + round(i · 10⁹ / rate_hz)`. Formats:
//! - [`read_client_server`]: the paper's Client (operator) / Server (robot)
//!   CSV pair — column 0 a µs time stamp, columns 1–9 `P, V, F` in x, y, z,
//!   trailing columns (`PacketRate`, `ForcePacketRate`) ignored, header names
//!   ignored. The server stamps are mapped to the client clock
//!   ([`ClockAlignment`]), and both sides are interpolated linearly onto
//!   `t_k = t_start + k / rate` for `t_start = max(first stamps)`,
//!   `k = 0 ..= floor((min(last stamps) − t_start) · rate)`.
//!   [`write_paper_csv`] / [`write_client_server`] write it, with a clock
//!   offset and per-stamp jitter supplied by the caller (`tactile-sim` draws
//!   it seeded and Gaussian).
//! - [`read_iotactilesim`]: IoTactileSim's `sDB.txt` (`MP_* → p_*`,
//!   `MV_* → v_*`, `SF_* → f_*`, time in ms at a constant step).
//! - [`read_delimited`] / [`write_delimited`]: CSV/TSV with a header, columns
//!   matched to the schema by name; [`read_npy`] / [`write_npy`]: `(n, C)`
//!   float64 or float32 arrays.
//! - [`resample`]: irregular time stamps (a middleware's "1 kHz" log with
//!   steps from 0.7 to 2 ms) onto the grid `t_0 + k·P`, each channel by its
//!   [`Resample`] method (default by kind: position and velocity linear,
//!   force held), a step longer than `max_gap_periods · P` a gap with no grid
//!   point inside it; [`read_delimited_with_gaps`] does it for a time column
//!   when [`DelimitedOptions::resample`] is set and returns the gaps.
//!
//! A truncated row, a non-numeric or non-finite cell, a wrong column count,
//! an empty or header-only file is a [`FormatError`] — never a shorter trace:
//! the file, where in it ([`Location`]: line, cell or array element) and what
//! was expected and found there ([`FormatErrorKind`]).
//!
//! # Recordings
//! [`Recorder`] writes MCAP: topics `/operator/in`, `/operator/out`,
//! `/robot/in`, `/robot/out` ([`SampleTopic`]) carry [`Sample::to_le_bytes`]
//! with message encoding [`SAMPLE_ENCODING`] and a schema record holding a
//! ROS 1 definition of the same bytes, [`SAMPLE_LAYOUT`] with the side's
//! channels named ([`sample_schema`]), so Foxglove plots them as recorded; `/events` and `/stats` carry JSON, each with the JSON
//! Schema its writer gives ([`JsonSchema`]). It closes a chunk
//! and flushes at least every [`RecorderOptions::flush_interval_ns`] of log
//! time, so a crash loses at most that much; [`read_recording`] reads a
//! crashed file up to its last complete chunk.
//!
//! # Windows and metrics
//! [`Split::chronological`] cuts rows into train 70 %, validation 15 %,
//! test 15 %; [`Normalisation`] (`z = (x − μ)/σ`) and [`ChannelStats`] come
//! from the training rows only. [`windows`] maps the last `W` rows of an
//! input subset to the next `H` rows of all channels, each window inside its
//! split. For a prediction `ŷ` (variance `σ²`) of truth `y` on channel `c`:
//! - `acc_rel`: share with `|ŷ − y| / (|y| + 10⁻⁸) < 0.1`;
//! - `acc_range`: share with `|ŷ − y| ≤ 0.1 · (P99_c − P1_c)`, percentiles
//!   of the training split, interpolated between ranks as NumPy does;
//! - `RMSE = sqrt(mean (ŷ − y)²)`, `NRMSE = RMSE / σ_c` (training std);
//! - `NLPD = mean [½ ln(2πσ²) + (y − ŷ)² / (2σ²)]`;
//! - coverage: share with `|y − ŷ| ≤ 1.959964 σ`.
//!
//! [`Evaluator`] reports them per channel (pooled over horizon steps), per
//! horizon step and per (step, channel); `overall` is the mean over channels,
//! the paper's "average over 9 channels".
//!
//! # Example
//! ```
//! use tactile_signal::{
//!     ChannelStats, Evaluator, Sample, Schema, Side, Split, SplitFractions, Trace,
//! };
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let schema = Schema::one_dof(Side::Operator);
//! let data: Vec<f64> = (0..100)
//!     .flat_map(|i| {
//!         let t = i as f64 * 1e-3;
//!         [t.sin(), t.cos(), 0.5]
//!     })
//!     .collect();
//! let trace = Trace::new(schema.clone(), 1000.0, 0, data)?;
//!
//! // A real sample on the wire, validated against the schema.
//! let sample = Sample::real(Side::Operator, 42, trace.time_ns(42) as u64, trace.row(42))?;
//! sample.validate(&schema)?;
//! assert_eq!(Sample::from_le_bytes(&sample.to_le_bytes())?, sample);
//!
//! // Score zero-order hold one step ahead on the test split.
//! let split = Split::chronological(trace.len(), SplitFractions::default())?;
//! let stats = ChannelStats::from_trace(&trace, split.train.clone())?;
//! let mut evaluator = Evaluator::new(1, stats)?;
//! for i in split.test.start + 1..split.test.end {
//!     evaluator.add(0, trace.row(i), trace.row(i - 1), None)?;
//! }
//! let report = evaluator.report()?;
//! assert_eq!(report.per_channel[2].rmse, 0.0);
//! assert!(report.overall.acc_range > 0.9);
//! # Ok(())
//! # }
//! ```
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod formats;
mod metrics;
mod named;
mod recording;
mod schema;
mod trace;
mod windows;
mod wire;

pub use formats::{
    ClientServerOptions, ClockAlignment, DelimitedOptions, DelimitedTrace, Delimiter, FormatError,
    FormatErrorKind, Location, Resample, ResampleError, ResampleOptions, ResampleReport, Resampled,
    STEP_TOLERANCE, TimeUnit, TraceFormat, detect_format, read_client_server, read_delimited,
    read_delimited_with_gaps, read_iotactilesim, read_npy, resample, write_client_server,
    write_delimited, write_npy, write_paper_csv,
};
pub use metrics::{
    ACC_RANGE_SHARE, ACC_REL_EPSILON, ACC_REL_THRESHOLD, ChannelStats, Evaluator, Metrics,
    MetricsError, MetricsReport, Z_95, evaluate,
};
pub use named::{SampleSchema, channel_fields, sample_schema};
pub use recording::{
    CHANNELS_METADATA, EVENTS_TOPIC, JSON_ENCODING, JSON_SCHEMA_ENCODING, JsonSchema,
    LEGACY_SAMPLE_ENCODING, ReceivedTrace, Recorded, Recorder, RecorderOptions, Recording,
    RecordingCompression, RecordingError, RotatingRecorder, RotationPolicy, SAMPLE_ENCODING,
    SAMPLE_SCHEMA_ENCODING, STATS_TOPIC, SampleTopic, read_recording,
};
pub use schema::{Axis, Channel, ChannelKind, Schema, SchemaError, Side, split_qualified};
pub use trace::{Trace, TraceError, TracePair};
pub use windows::{
    Normalisation, Split, SplitFractions, SupervisedData, WindowError, WindowSpec, Windows,
    windows, windows_between_gaps,
};
pub use wire::{
    MAX_CHANNELS, MAX_SEQUENCE, PredictorId, Reject, RejectReason, SAMPLE_LAYOUT, SAMPLE_SIZE,
    SAMPLE_TYPE_NAME, Sample, SampleFlags, WIRE_VERSION, WireError,
};
