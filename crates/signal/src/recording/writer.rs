//! The MCAP writer: one file, chunked, flushed on a log-time interval.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use super::{
    CHANNELS_METADATA, EVENTS_TOPIC, JSON_ENCODING, JSON_SCHEMA_ENCODING, RecordingError,
    SAMPLE_ENCODING, SAMPLE_SCHEMA_ENCODING, STATS_TOPIC, SampleTopic,
};
use crate::named::sample_schema;
use crate::schema::Side;
use crate::wire::{SAMPLE_SIZE, Sample};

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
    /// Unix permission bits of a file [`Recorder::create`] makes (default
    /// `0o600`: a recording of a person's motion is theirs alone).
    pub mode: u32,
    /// Channel names of the operator's then the robot's schema, stored in
    /// each sample topic's metadata ([`CHANNELS_METADATA`]) and as the
    /// fields of its side's schema ([`sample_schema`]); empty when unknown.
    pub channel_names: [Vec<String>; 2],
    /// The schema of the `/events` objects (none: schemaless JSON).
    pub events_schema: Option<JsonSchema>,
    /// The schema of the `/stats` objects.
    pub stats_schema: Option<JsonSchema>,
}

/// A JSON Schema for a JSON topic: Foxglove reads the field names and types
/// from it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JsonSchema {
    /// The schema record's name (the message type).
    pub name: String,
    /// The JSON Schema document.
    pub schema: String,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        RecorderOptions {
            compression: RecordingCompression::Zstd,
            chunk_size: 1 << 20,
            flush_interval_ns: 1_000_000_000,
            mode: 0o600,
            channel_names: [Vec::new(), Vec::new()],
            events_schema: None,
            stats_schema: None,
        }
    }
}

/// Writes a gateway recording in the tactile MCAP layout.
///
/// Topics `/operator/in`, `/operator/out`, `/robot/in`, `/robot/out` carry
/// [`Sample::to_le_bytes`] with message encoding [`SAMPLE_ENCODING`] and
/// their side's schema record ([`SAMPLE_SCHEMA_ENCODING`], from
/// [`sample_schema`]: the channels named where the options name them); `/events` and `/stats` carry JSON objects (encoding
/// `json`, with the [`JsonSchema`] given in the options or none). Message `log_time` is the gateway's clock;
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
    pub(super) path: Option<PathBuf>,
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
    /// Creates `path`, which must not exist (an existing recording is never
    /// overwritten), with permissions `options.mode`, and writes the header,
    /// schema and channels.
    pub fn create(
        path: impl AsRef<Path>,
        options: &RecorderOptions,
    ) -> Result<Self, RecordingError> {
        use std::os::unix::fs::OpenOptionsExt;
        let path = path.as_ref();
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(options.mode)
            .open(path)
            .map_err(|source| RecordingError::Io {
                path: path.to_owned(),
                source,
            })?;
        let mut recorder = Recorder::new(BufWriter::new(file), options)?;
        recorder.path = Some(path.to_owned());
        Ok(recorder)
    }
}

impl Recorder<BufWriter<File>> {
    /// Finishes the recording and waits until the file is on disk (fsync),
    /// so a rotation or a shutdown never leaves a closed file in the page
    /// cache only.
    pub fn finish_synced(self) -> Result<(), RecordingError> {
        let path = self.path.clone().unwrap_or_default();
        let writer = self.finish()?;
        let file = writer.into_inner().map_err(|e| RecordingError::Io {
            path: path.clone(),
            source: e.into_error(),
        })?;
        file.sync_all()
            .map_err(|source| RecordingError::Io { path, source })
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
        let mut schemas = [0u16; 2];
        for side in Side::ALL {
            let names = &options.channel_names[usize::from(side.as_u8())];
            let schema = sample_schema(side, names);
            schemas[usize::from(side.as_u8())] = writer
                .add_schema(
                    &schema.name,
                    SAMPLE_SCHEMA_ENCODING,
                    schema.definition.as_bytes(),
                )
                .map_err(mcap_err)?;
        }
        let mut sample_channels = [0u16; 4];
        for topic in SampleTopic::ALL {
            let schema = schemas[usize::from(topic.side().as_u8())];
            let mut metadata = BTreeMap::from([
                ("side".to_owned(), topic.side().name().to_owned()),
                ("sample-size".to_owned(), SAMPLE_SIZE.to_string()),
            ]);
            let names = &options.channel_names[usize::from(topic.side().as_u8())];
            if !names.is_empty() {
                metadata.insert(CHANNELS_METADATA.to_owned(), names.join(","));
            }
            sample_channels[topic.index()] = writer
                .add_channel(schema, topic.topic(), SAMPLE_ENCODING, &metadata)
                .map_err(mcap_err)?;
        }
        let mut json_channel = |topic: &str, schema: &Option<JsonSchema>| {
            let schema = match schema {
                Some(s) => writer
                    .add_schema(&s.name, JSON_SCHEMA_ENCODING, s.schema.as_bytes())
                    .map_err(mcap_err)?,
                None => 0,
            };
            writer
                .add_channel(schema, topic, JSON_ENCODING, &BTreeMap::new())
                .map_err(mcap_err)
        };
        let events_channel = json_channel(EVENTS_TOPIC, &options.events_schema)?;
        let stats_channel = json_channel(STATS_TOPIC, &options.stats_schema)?;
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
