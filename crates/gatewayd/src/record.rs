use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::time::{Duration, Instant};

use crate::config::RecordingConfig;
use tactile_signal::{SAMPLE_LAYOUT, Sample, Side};

/// Recording failures, naming the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// The directory or file could not be created.
    #[error("cannot create recording {path}: {source}")]
    Create {
        /// The path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("recording {path}: {message}")]
    Write {
        /// The path.
        path: PathBuf,
        /// The writer's message.
        message: String,
    },
}

/// The topics of a recording (the MCAP layout of interfaces.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleTopic {
    /// What the gateway received from a side.
    In(Side),
    /// What the gateway published of a side's stream.
    Out(Side),
}

impl SampleTopic {
    /// The MCAP topic name.
    pub const fn topic(self) -> &'static str {
        match self {
            SampleTopic::In(Side::Operator) => "/operator/in",
            SampleTopic::Out(Side::Operator) => "/operator/out",
            SampleTopic::In(Side::Robot) => "/robot/in",
            SampleTopic::Out(Side::Robot) => "/robot/out",
        }
    }
    const ALL: [SampleTopic; 4] = [
        SampleTopic::In(Side::Operator),
        SampleTopic::Out(Side::Operator),
        SampleTopic::In(Side::Robot),
        SampleTopic::Out(Side::Robot),
    ];
}

#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // Samples dominate; boxing them would allocate per record.
enum Record {
    Sample {
        topic: SampleTopic,
        log_ns: u64,
        sample: Sample,
    },
    Json {
        stats: bool,
        log_ns: u64,
        text: String,
    },
}

/// Records a session to MCAP on a writer thread, so that compression and
/// disk I/O never block the forwarding loop. The loop hands records over a
/// bounded queue; when the queue is full the record is dropped and counted
/// rather than stall the stream.
#[derive(Debug)]
pub struct Recording {
    tx: Option<SyncSender<Record>>,
    dropped: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<Result<Vec<PathBuf>, RecordError>>>,
}

impl Recording {
    /// Starts recording into `config.directory`; files are named
    /// `<prefix>-<unix seconds>-<part>.mcap`.
    pub fn start(config: &RecordingConfig, prefix: &str) -> Result<Recording, RecordError> {
        std::fs::create_dir_all(&config.directory).map_err(|source| RecordError::Create {
            path: config.directory.clone(),
            source,
        })?;
        let stamp = crate::clock::wall_ns() / 1_000_000_000;
        let base = config.directory.join(format!("{prefix}-{stamp}"));
        let first = Part::open(&base, 0)?;
        let (tx, rx) = std::sync::mpsc::sync_channel(config.queue_capacity);
        let cfg = config.clone();
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || write_loop(&rx, &cfg, &base, first))
            .map_err(|source| RecordError::Create {
                path: config.directory.clone(),
                source,
            })?;
        Ok(Recording {
            tx: Some(tx),
            dropped: Arc::new(AtomicU64::new(0)),
            thread: Some(thread),
        })
    }

    fn send(&self, record: Record) {
        if let Some(tx) = &self.tx
            && let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) = tx.try_send(record)
        {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Records a sample (its raw repr(C) bytes).
    pub fn sample(&self, topic: SampleTopic, log_ns: u64, sample: &Sample) {
        self.send(Record::Sample {
            topic,
            log_ns,
            sample: *sample,
        });
    }

    /// Records a JSON event on `/events`.
    pub fn event(&self, log_ns: u64, text: String) {
        self.send(Record::Json {
            stats: false,
            log_ns,
            text,
        });
    }

    /// Records a JSON stats snapshot on `/stats`.
    pub fn stats(&self, log_ns: u64, text: String) {
        self.send(Record::Json {
            stats: true,
            log_ns,
            text,
        });
    }

    /// Records dropped because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Drains the queue, finishes the file and returns the files written.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, RecordError> {
        self.tx = None;
        match self.thread.take() {
            Some(t) => t.join().unwrap_or_else(|_| {
                Err(RecordError::Write {
                    path: PathBuf::new(),
                    message: "recorder thread panicked".into(),
                })
            }),
            None => Ok(Vec::new()),
        }
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

struct Part {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    sample_channels: [u16; 4],
    events: u16,
    stats: u16,
    sequence: u32,
    bytes: u64,
    opened: Instant,
}

impl Part {
    fn open(base: &Path, index: u32) -> Result<Part, RecordError> {
        let path = PathBuf::from(format!("{}-{index:03}.mcap", base.display()));
        let fail = |message: String| RecordError::Write {
            path: path.clone(),
            message,
        };
        let file = File::create(&path).map_err(|source| RecordError::Create {
            path: path.clone(),
            source,
        })?;
        let mut writer = mcap::WriteOptions::new()
            .profile("tactile")
            .chunk_size(Some(256 * 1024))
            .create(BufWriter::new(file))
            .map_err(|e| fail(e.to_string()))?;
        let schema = writer
            .add_schema(
                "tactile.Sample.v1",
                "tactile.layout.v1",
                SAMPLE_LAYOUT.as_bytes(),
            )
            .map_err(|e| fail(e.to_string()))?;
        let meta = BTreeMap::new();
        let mut sample_channels = [0u16; 4];
        for (slot, topic) in sample_channels.iter_mut().zip(SampleTopic::ALL) {
            *slot = writer
                .add_channel(schema, topic.topic(), "tactile.sample.v1", &meta)
                .map_err(|e| fail(e.to_string()))?;
        }
        let events = writer
            .add_channel(0, "/events", "json", &meta)
            .map_err(|e| fail(e.to_string()))?;
        let stats = writer
            .add_channel(0, "/stats", "json", &meta)
            .map_err(|e| fail(e.to_string()))?;
        Ok(Part {
            path,
            writer,
            sample_channels,
            events,
            stats,
            sequence: 0,
            bytes: 0,
            opened: Instant::now(),
        })
    }

    fn write(&mut self, record: &Record) -> Result<(), RecordError> {
        let encoded;
        let (channel_id, log_time, data): (u16, u64, &[u8]) = match record {
            Record::Sample {
                topic,
                log_ns,
                sample,
            } => {
                let index = SampleTopic::ALL
                    .iter()
                    .position(|t| t == topic)
                    .unwrap_or(0);
                encoded = sample.to_le_bytes();
                (self.sample_channels[index], *log_ns, &encoded)
            }
            Record::Json {
                stats,
                log_ns,
                text,
            } => (
                if *stats { self.stats } else { self.events },
                *log_ns,
                text.as_bytes(),
            ),
        };
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.bytes += data.len() as u64 + 31;
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| RecordError::Write {
                path: self.path.clone(),
                message: e.to_string(),
            })
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        self.writer.flush().map_err(|e| RecordError::Write {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }

    fn finish(mut self) -> Result<PathBuf, RecordError> {
        self.writer.finish().map_err(|e| RecordError::Write {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        Ok(self.path)
    }
}

fn write_loop(
    rx: &Receiver<Record>,
    cfg: &RecordingConfig,
    base: &Path,
    first: Part,
) -> Result<Vec<PathBuf>, RecordError> {
    let mut part = first;
    let mut index = 0;
    let mut files = Vec::new();
    let mut last_flush = Instant::now();
    let tick = (cfg.flush_interval / 4).max(Duration::from_millis(10));
    loop {
        match rx.recv_timeout(tick) {
            Ok(record) => part.write(&record)?,
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        if last_flush.elapsed() >= cfg.flush_interval {
            part.flush()?;
            last_flush = Instant::now();
        }
        if part.bytes >= cfg.rotate_size_bytes || part.opened.elapsed() >= cfg.rotate_interval {
            index += 1;
            let next = Part::open(base, index)?;
            files.push(std::mem::replace(&mut part, next).finish()?);
        }
    }
    files.push(part.finish()?);
    Ok(files)
}
