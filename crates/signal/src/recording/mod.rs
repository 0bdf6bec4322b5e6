//! Gateway recordings in MCAP: the layout (topics, encodings), the writer,
//! the rotating writer and the reader.

mod error;
mod framing;
mod read;
mod received;
mod rotate;
mod writer;

pub use error::RecordingError;
pub use read::{Recorded, Recording, read_recording};
pub use received::ReceivedTrace;
pub use rotate::{RotatingRecorder, RotationPolicy};
pub use writer::{JsonSchema, Recorder, RecorderOptions, RecordingCompression};

use crate::schema::Side;

/// Message encoding of the sample topics: the raw little-endian
/// [`Sample`](crate::Sample) bytes, which are also the ROS 1 serialisation of
/// [`SAMPLE_LAYOUT`](crate::SAMPLE_LAYOUT), so Foxglove decodes them as they are.
pub const SAMPLE_ENCODING: &str = "ros1";
/// The sample topics' encoding in recordings written before they carried a
/// ROS 1 schema: the same bytes, still read.
pub const LEGACY_SAMPLE_ENCODING: &str = "tactile.sample.v1";
/// Encoding of the sample topics' schema records
/// ([`sample_schema`](crate::sample_schema)): ROS 1 message definitions of
/// the same bytes.
pub const SAMPLE_SCHEMA_ENCODING: &str = "ros1msg";
/// Encoding of the JSON topics' schema records ([`JsonSchema`]).
pub const JSON_SCHEMA_ENCODING: &str = "jsonschema";
/// Channel metadata key of a sample topic: its side's channel names, comma-separated.
pub const CHANNELS_METADATA: &str = "channels";
/// Topic of gateway events (JSON objects).
pub const EVENTS_TOPIC: &str = "/events";
/// Topic of periodic gateway statistics (JSON objects).
pub const STATS_TOPIC: &str = "/stats";
/// Message encoding of [`EVENTS_TOPIC`] and [`STATS_TOPIC`].
pub const JSON_ENCODING: &str = "json";

/// The four sample topics of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SampleTopic {
    /// `/operator/in`: operator samples as they reached the gateway.
    OperatorIn,
    /// `/operator/out`: operator samples the gateway published (real or predicted).
    OperatorOut,
    /// `/robot/in`: robot samples as they reached the gateway.
    RobotIn,
    /// `/robot/out`: robot samples the gateway published.
    RobotOut,
}

impl SampleTopic {
    /// All four, in topic-name order of [`SampleTopic::topic`].
    pub const ALL: [SampleTopic; 4] = [
        SampleTopic::OperatorIn,
        SampleTopic::OperatorOut,
        SampleTopic::RobotIn,
        SampleTopic::RobotOut,
    ];

    /// The topic for `side`, inbound (`true`) or outbound.
    pub const fn new(side: Side, inbound: bool) -> SampleTopic {
        match (side, inbound) {
            (Side::Operator, true) => SampleTopic::OperatorIn,
            (Side::Operator, false) => SampleTopic::OperatorOut,
            (Side::Robot, true) => SampleTopic::RobotIn,
            (Side::Robot, false) => SampleTopic::RobotOut,
        }
    }

    /// The MCAP topic name.
    pub const fn topic(self) -> &'static str {
        match self {
            SampleTopic::OperatorIn => "/operator/in",
            SampleTopic::OperatorOut => "/operator/out",
            SampleTopic::RobotIn => "/robot/in",
            SampleTopic::RobotOut => "/robot/out",
        }
    }

    /// The side whose samples the topic carries.
    pub const fn side(self) -> Side {
        match self {
            SampleTopic::OperatorIn | SampleTopic::OperatorOut => Side::Operator,
            SampleTopic::RobotIn | SampleTopic::RobotOut => Side::Robot,
        }
    }

    pub(super) fn from_topic(topic: &str) -> Option<SampleTopic> {
        SampleTopic::ALL.into_iter().find(|t| t.topic() == topic)
    }

    /// The position in [`SampleTopic::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }
}
