use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use crate::schema::{Schema, Side};
use crate::trace::Trace;
use crate::wire::{SAMPLE_LAYOUT, SAMPLE_SIZE, SAMPLE_TYPE_NAME, Sample, WireError};

/// Message encoding of the sample topics: the raw little-endian [`Sample`] bytes.
pub const SAMPLE_ENCODING: &str = "tactile.sample.v1";
/// Encoding of the schema record that describes the [`Sample`] layout; its
/// data is [`SAMPLE_LAYOUT`] as UTF-8 text.
pub const SAMPLE_SCHEMA_ENCODING: &str = "tactile.layout.v1";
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

    fn from_topic(topic: &str) -> Option<SampleTopic> {
        SampleTopic::ALL.into_iter().find(|t| t.topic() == topic)
    }

    const fn index(self) -> usize {
        self as usize
    }
}

/// Chunk compression of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum RecordingCompression {
    /// Uncompressed chunks.
    None,
    /// Zstandard (the default: samples compress several-fold).
    #[default]
    Zstd,
    /// LZ4.
    Lz4,
}

/// Options for [`Recorder`].
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderOptions {
    /// Chunk compression.
    pub compression: RecordingCompression,
    /// Target chunk size, bytes before compression.
    pub chunk_size: u64,
    /// The recorder closes the current chunk and flushes to the OS whenever a
    /// message's log time is this far past the previous flush, so a crash
    /// loses at most this much (default 1 s).
    pub flush_interval_ns: u64,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        RecorderOptions {
            compression: RecordingCompression::Zstd,
            chunk_size: 1 << 20,
            flush_interval_ns: 1_000_000_000,
        }
    }
}

/// Writes a gateway recording in the tactile MCAP layout.
///
/// Topics `/operator/in`, `/operator/out`, `/robot/in`, `/robot/out` carry
/// [`Sample::to_le_bytes`] with message encoding [`SAMPLE_ENCODING`] and the
/// schema record `tactile.Sample.v1` ([`SAMPLE_SCHEMA_ENCODING`], data
/// [`SAMPLE_LAYOUT`]); `/events` and `/stats` carry JSON objects (encoding
/// `json`, no schema). Message `log_time` is the gateway's clock;
/// `publish_time` is the sample's `source_time_ns` (the log time for JSON).
pub struct Recorder<W: Write + Seek = BufWriter<File>> {
    writer: mcap::Writer<W>,
    sample_channels: [u16; 4],
    events_channel: u16,
    stats_channel: u16,
    sequences: [u32; 6],
    flush_interval_ns: u64,
    last_flush_ns: Option<u64>,
    bytes: u64,
    first_log_ns: Option<u64>,
    last_log_ns: Option<u64>,
    path: Option<PathBuf>,
}

impl<W: Write + Seek> std::fmt::Debug for Recorder<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("bytes", &self.bytes)
            .finish_non_exhaustive()
    }
}

impl Recorder<BufWriter<File>> {
    /// Creates (truncates) `path` and writes the header, schema and channels.
    pub fn create(
        path: impl AsRef<Path>,
        options: &RecorderOptions,
    ) -> Result<Self, RecordingError> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|source| RecordingError::Io {
            path: path.to_owned(),
            source,
        })?;
        let mut recorder = Recorder::new(BufWriter::new(file), options)?;
        recorder.path = Some(path.to_owned());
        Ok(recorder)
    }
}

impl<W: Write + Seek> Recorder<W> {
    /// Starts a recording on any seekable writer.
    pub fn new(writer: W, options: &RecorderOptions) -> Result<Self, RecordingError> {
        let compression = match options.compression {
            RecordingCompression::None => None,
            RecordingCompression::Zstd => Some(mcap::Compression::Zstd),
            RecordingCompression::Lz4 => Some(mcap::Compression::Lz4),
        };
        let mcap_err = |source| RecordingError::Mcap { path: None, source };
        let mut writer = mcap::WriteOptions::new()
            .compression(compression)
            .chunk_size(Some(options.chunk_size))
            .profile("tactile")
            .library(concat!("tactile-signal ", env!("CARGO_PKG_VERSION")))
            .create(writer)
            .map_err(mcap_err)?;
        let schema = writer
            .add_schema(
                SAMPLE_TYPE_NAME,
                SAMPLE_SCHEMA_ENCODING,
                SAMPLE_LAYOUT.as_bytes(),
            )
            .map_err(mcap_err)?;
        let mut sample_channels = [0u16; 4];
        for topic in SampleTopic::ALL {
            let metadata = BTreeMap::from([
                ("side".to_owned(), topic.side().name().to_owned()),
                ("sample-size".to_owned(), SAMPLE_SIZE.to_string()),
            ]);
            sample_channels[topic.index()] = writer
                .add_channel(schema, topic.topic(), SAMPLE_ENCODING, &metadata)
                .map_err(mcap_err)?;
        }
        let none = BTreeMap::new();
        let events_channel = writer
            .add_channel(0, EVENTS_TOPIC, JSON_ENCODING, &none)
            .map_err(mcap_err)?;
        let stats_channel = writer
            .add_channel(0, STATS_TOPIC, JSON_ENCODING, &none)
            .map_err(mcap_err)?;
        Ok(Recorder {
            writer,
            sample_channels,
            events_channel,
            stats_channel,
            sequences: [0; 6],
            flush_interval_ns: options.flush_interval_ns,
            last_flush_ns: None,
            bytes: 0,
            first_log_ns: None,
            last_log_ns: None,
            path: None,
        })
    }

    fn mcap_err(&self, source: mcap::McapError) -> RecordingError {
        RecordingError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    fn write(
        &mut self,
        slot: usize,
        channel_id: u16,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequences[slot],
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.sequences[slot] = self.sequences[slot].wrapping_add(1);
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| self.mcap_err(e))?;
        // Record header (opcode, length, channel, sequence, two times) plus data.
        self.bytes += 31 + data.len() as u64;
        self.first_log_ns.get_or_insert(log_time_ns);
        self.last_log_ns = Some(self.last_log_ns.map_or(log_time_ns, |t| t.max(log_time_ns)));
        match self.last_flush_ns {
            None => self.last_flush_ns = Some(log_time_ns),
            Some(last) if log_time_ns.saturating_sub(last) >= self.flush_interval_ns => {
                self.flush()?;
                self.last_flush_ns = Some(log_time_ns);
            }
            Some(_) => {}
        }
        Ok(())
    }

    /// Appends `sample` to `topic` at gateway time `log_time_ns`.
    pub fn write_sample(
        &mut self,
        topic: SampleTopic,
        log_time_ns: u64,
        sample: &Sample,
    ) -> Result<(), RecordingError> {
        let bytes = sample.to_le_bytes();
        let channel = self.sample_channels[topic.index()];
        self.write(
            topic.index(),
            channel,
            log_time_ns,
            sample.source_time_ns,
            &bytes,
        )
    }

    /// Appends a JSON event (any serialisable value, normally an object).
    pub fn write_event(
        &mut self,
        log_time_ns: u64,
        event: &impl serde::Serialize,
    ) -> Result<(), RecordingError> {
        self.write_json(4, EVENTS_TOPIC, self.events_channel, log_time_ns, event)
    }

    /// Appends a JSON statistics record.
    pub fn write_stats(
        &mut self,
        log_time_ns: u64,
        stats: &impl serde::Serialize,
    ) -> Result<(), RecordingError> {
        self.write_json(5, STATS_TOPIC, self.stats_channel, log_time_ns, stats)
    }

    /// Serialises `value` and appends it to the JSON topic at `slot`.
    fn write_json(
        &mut self,
        slot: usize,
        topic: &'static str,
        channel: u16,
        log_time_ns: u64,
        value: &impl serde::Serialize,
    ) -> Result<(), RecordingError> {
        let data = serde_json::to_vec(value).map_err(|source| RecordingError::Json {
            topic,
            index: self.sequences[slot] as usize,
            source,
        })?;
        self.write(slot, channel, log_time_ns, log_time_ns, &data)
    }

    /// Closes the current chunk and flushes it to the OS: everything written
    /// so far survives a crash of this process.
    pub fn flush(&mut self) -> Result<(), RecordingError> {
        self.writer.flush().map_err(|e| self.mcap_err(e))
    }

    /// Approximate bytes of message records written (before compression).
    pub fn bytes_written(&self) -> u64 {
        self.bytes
    }

    /// Log-time span of the messages so far, nanoseconds.
    pub fn duration_ns(&self) -> u64 {
        match (self.first_log_ns, self.last_log_ns) {
            (Some(a), Some(b)) => b - a,
            _ => 0,
        }
    }

    /// Writes the summary and footer and returns the writer.
    pub fn finish(mut self) -> Result<W, RecordingError> {
        self.writer.finish().map_err(|e| self.mcap_err(e))?;
        let mut inner = self.writer.into_inner();
        inner.flush().map_err(|source| RecordingError::Io {
            path: self.path.clone().unwrap_or_default(),
            source,
        })?;
        Ok(inner)
    }
}

/// When a [`RotatingRecorder`] starts a new file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RotationPolicy {
    /// Rotate once a file holds this many message bytes (before compression).
    pub max_bytes: Option<u64>,
    /// Rotate once a file spans this much log time.
    pub max_duration_ns: Option<u64>,
}

/// A [`Recorder`] that writes `<dir>/<prefix>-<NNNNNN>.mcap`, starting a new
/// file whenever the [`RotationPolicy`] says so. Each file is a complete
/// recording with its own schema and channels.
#[derive(Debug)]
pub struct RotatingRecorder {
    dir: PathBuf,
    prefix: String,
    options: RecorderOptions,
    policy: RotationPolicy,
    index: u32,
    current: Option<Recorder>,
    finished: Vec<PathBuf>,
}

impl RotatingRecorder {
    /// Creates `dir` if needed and opens the first file.
    pub fn new(
        dir: impl AsRef<Path>,
        prefix: &str,
        options: RecorderOptions,
        policy: RotationPolicy,
    ) -> Result<Self, RecordingError> {
        let dir = dir.as_ref().to_owned();
        std::fs::create_dir_all(&dir).map_err(|source| RecordingError::Io {
            path: dir.clone(),
            source,
        })?;
        let mut rotating = RotatingRecorder {
            dir,
            prefix: prefix.to_owned(),
            options,
            policy,
            index: 0,
            current: None,
            finished: Vec::new(),
        };
        rotating.open_next()?;
        Ok(rotating)
    }

    fn path_of(&self, index: u32) -> PathBuf {
        self.dir.join(format!("{}-{index:06}.mcap", self.prefix))
    }

    fn open_next(&mut self) -> Result<(), RecordingError> {
        let path = self.path_of(self.index);
        self.current = Some(Recorder::create(&path, &self.options)?);
        self.index += 1;
        Ok(())
    }

    fn rotate_if_due(&mut self) -> Result<(), RecordingError> {
        let due = self.current.as_ref().is_some_and(|r| {
            self.policy
                .max_bytes
                .is_some_and(|m| r.bytes_written() >= m)
                || self
                    .policy
                    .max_duration_ns
                    .is_some_and(|m| r.duration_ns() >= m)
        });
        if due {
            self.close_current()?;
            self.open_next()?;
        }
        Ok(())
    }

    fn close_current(&mut self) -> Result<(), RecordingError> {
        if let Some(recorder) = self.current.take() {
            let path = recorder.path.clone().unwrap_or_default();
            recorder.finish()?;
            self.finished.push(path);
        }
        Ok(())
    }

    fn recorder(&mut self) -> Result<&mut Recorder, RecordingError> {
        if self.current.is_none() {
            self.open_next()?;
        }
        Ok(self.current.as_mut().expect("opened above"))
    }

    /// See [`Recorder::write_sample`].
    pub fn write_sample(
        &mut self,
        topic: SampleTopic,
        log_time_ns: u64,
        sample: &Sample,
    ) -> Result<(), RecordingError> {
        self.rotate_if_due()?;
        self.recorder()?.write_sample(topic, log_time_ns, sample)
    }

    /// See [`Recorder::write_event`].
    pub fn write_event(
        &mut self,
        log_time_ns: u64,
        event: &impl serde::Serialize,
    ) -> Result<(), RecordingError> {
        self.rotate_if_due()?;
        self.recorder()?.write_event(log_time_ns, event)
    }

    /// See [`Recorder::write_stats`].
    pub fn write_stats(
        &mut self,
        log_time_ns: u64,
        stats: &impl serde::Serialize,
    ) -> Result<(), RecordingError> {
        self.rotate_if_due()?;
        self.recorder()?.write_stats(log_time_ns, stats)
    }

    /// See [`Recorder::flush`].
    pub fn flush(&mut self) -> Result<(), RecordingError> {
        self.recorder()?.flush()
    }

    /// The file being written.
    pub fn current_path(&self) -> PathBuf {
        self.path_of(self.index.saturating_sub(1))
    }

    /// Finishes the open file and returns every file written, in order.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, RecordingError> {
        self.close_current()?;
        Ok(self.finished)
    }
}

/// One message of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded<T> {
    /// The gateway's clock when recorded, ns.
    pub log_time_ns: u64,
    /// The producer's time (the sample's `source_time_ns`), ns.
    pub publish_time_ns: u64,
    /// The message.
    pub value: T,
}

/// Everything [`read_recording`] found in a file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    /// Samples per topic, in file order, indexed as [`Recording::samples`].
    pub sample_topics: [Vec<Recorded<Sample>>; 4],
    /// `/events`, in file order.
    pub events: Vec<Recorded<serde_json::Value>>,
    /// `/stats`, in file order.
    pub stats: Vec<Recorded<serde_json::Value>>,
    /// Topics present that are not part of the layout, with message counts.
    pub other_topics: BTreeMap<String, usize>,
    /// False when the file ends without its footer (the recorder did not
    /// finish, e.g. a crash): everything up to the last complete chunk is here.
    pub complete: bool,
}

impl Recording {
    /// The samples of one topic.
    pub fn samples(&self, topic: SampleTopic) -> &[Recorded<Sample>] {
        &self.sample_topics[topic.index()]
    }

    /// The values of one topic as a uniform trace. Sequence numbers must be
    /// consecutive (true of the `/out` topics, one sample per tick); `t0_ns`
    /// is the first sample's `source_time_ns`.
    pub fn trace(
        &self,
        topic: SampleTopic,
        schema: &Schema,
        rate_hz: f64,
    ) -> Result<Trace, RecordingError> {
        let samples = self.samples(topic);
        let mut data = Vec::with_capacity(samples.len() * schema.len());
        for (index, recorded) in samples.iter().enumerate() {
            let s = &recorded.value;
            if let Err(reject) = s.validate(schema) {
                return Err(RecordingError::InvalidSample {
                    topic: topic.topic(),
                    index,
                    reject,
                });
            }
            if index > 0 && s.sequence != samples[index - 1].value.sequence.wrapping_add(1) {
                return Err(RecordingError::SequenceGap {
                    topic: topic.topic(),
                    index,
                    expected: samples[index - 1].value.sequence.wrapping_add(1),
                    found: s.sequence,
                });
            }
            data.extend_from_slice(s.values());
        }
        let t0_ns = samples.first().map_or(0, |s| s.value.source_time_ns as i64);
        Ok(Trace::new(schema.clone(), rate_hz, t0_ns, data)?)
    }
}

/// Reads a recording written by [`Recorder`] (or any MCAP file using the
/// layout). A file cut short by a crash reads up to its last complete chunk,
/// with `complete = false`; a file with its footer must read without error.
pub fn read_recording(path: impl AsRef<Path>) -> Result<Recording, RecordingError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| RecordingError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mcap_err = |source| RecordingError::Mcap {
        path: Some(path.to_owned()),
        source,
    };
    let ends_with_magic = bytes.len() >= 2 * mcap::MAGIC.len() && bytes.ends_with(mcap::MAGIC);
    let options = if ends_with_magic {
        Default::default()
    } else {
        mcap::read::Options::IgnoreEndMagic.into()
    };
    let stream = mcap::MessageStream::new_with_options(&bytes, options).map_err(mcap_err)?;
    let mut recording = Recording {
        complete: ends_with_magic,
        ..Recording::default()
    };
    for message in stream {
        let message = match message {
            Ok(m) => m,
            Err(_) if !ends_with_magic => break,
            Err(e) => return Err(mcap_err(e)),
        };
        let topic = message.channel.topic.as_str();
        let encoding = message.channel.message_encoding.as_str();
        if let Some(sample_topic) = SampleTopic::from_topic(topic) {
            if encoding != SAMPLE_ENCODING {
                return Err(RecordingError::WrongEncoding {
                    path: path.to_owned(),
                    topic: sample_topic.topic(),
                    found: encoding.to_owned(),
                });
            }
            let list = &mut recording.sample_topics[sample_topic.index()];
            let value = Sample::from_le_bytes(&message.data).map_err(|source| {
                RecordingError::BadSample {
                    path: path.to_owned(),
                    topic: sample_topic.topic(),
                    index: list.len(),
                    source,
                }
            })?;
            list.push(Recorded {
                log_time_ns: message.log_time,
                publish_time_ns: message.publish_time,
                value,
            });
        } else if topic == EVENTS_TOPIC || topic == STATS_TOPIC {
            let static_topic = if topic == EVENTS_TOPIC {
                EVENTS_TOPIC
            } else {
                STATS_TOPIC
            };
            if encoding != JSON_ENCODING {
                return Err(RecordingError::WrongEncoding {
                    path: path.to_owned(),
                    topic: static_topic,
                    found: encoding.to_owned(),
                });
            }
            let list = if topic == EVENTS_TOPIC {
                &mut recording.events
            } else {
                &mut recording.stats
            };
            let value =
                serde_json::from_slice(&message.data).map_err(|source| RecordingError::Json {
                    topic: static_topic,
                    index: list.len(),
                    source,
                })?;
            list.push(Recorded {
                log_time_ns: message.log_time,
                publish_time_ns: message.publish_time,
                value,
            });
        } else {
            *recording.other_topics.entry(topic.to_owned()).or_default() += 1;
        }
    }
    Ok(recording)
}

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The file could not be created, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP writer or reader failed.
    #[error("{}: MCAP: {source}", path.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "recording".into()))]
    Mcap {
        /// The file, when known.
        path: Option<PathBuf>,
        /// The mcap crate's error.
        source: mcap::McapError,
    },
    /// A layout topic uses an unexpected message encoding.
    #[error("{}: topic {topic} has message encoding {found:?}", path.display())]
    WrongEncoding {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: &'static str,
        /// The encoding found.
        found: String,
    },
    /// A sample message is not [`SAMPLE_SIZE`] bytes.
    #[error("{}: {topic} message {index}: {source}", path.display())]
    BadSample {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: &'static str,
        /// 0-based message index within the topic.
        index: usize,
        /// The decoding error.
        source: WireError,
    },
    /// A JSON message could not be encoded or decoded.
    #[error("{topic} message {index}: {source}")]
    Json {
        /// The topic.
        topic: &'static str,
        /// 0-based message index within the topic.
        index: usize,
        /// The JSON error.
        source: serde_json::Error,
    },
    /// A sample failed validation while building a trace.
    #[error("{topic} message {index}: {reject}")]
    InvalidSample {
        /// The topic.
        topic: &'static str,
        /// 0-based message index within the topic.
        index: usize,
        /// Why.
        reject: crate::wire::Reject,
    },
    /// Sequence numbers skip while building a trace.
    #[error("{topic} message {index}: sequence {found}, expected {expected}")]
    SequenceGap {
        /// The topic.
        topic: &'static str,
        /// 0-based message index within the topic.
        index: usize,
        /// The next sequence expected.
        expected: u64,
        /// The sequence found.
        found: u64,
    },
    /// The samples do not form a valid trace.
    #[error(transparent)]
    Trace(#[from] crate::trace::TraceError),
}
