use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::config::RecordingConfig;
pub use tactile_signal::SampleTopic;
use tactile_signal::{RecorderOptions, RecordingError, RotatingRecorder, RotationPolicy, Sample};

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
    /// The MCAP writer (the signal crate's recorder) failed; it names the file.
    #[error(transparent)]
    Write(#[from] RecordingError),
    /// The writer thread panicked.
    #[error("the recorder thread panicked")]
    Panicked,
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
        value: serde_json::Value,
    },
}

/// Records a session to MCAP on a writer thread, so that compression and
/// disk I/O never block the forwarding loop. The loop hands records over a
/// bounded queue; when the queue is full, or the writer has failed (a full
/// disk, an I/O error), the record is dropped and counted rather than stall
/// the stream. A failure is logged by the writer thread the moment it
/// happens and stays visible through [`SessionRecorder::failure`].
#[derive(Debug)]
pub struct SessionRecorder {
    tx: Option<SyncSender<Record>>,
    dropped: Arc<AtomicU64>,
    failed: Arc<AtomicBool>,
    failure: Arc<Mutex<Option<String>>>,
    thread: Option<std::thread::JoinHandle<Result<Vec<PathBuf>, RecordError>>>,
}

impl SessionRecorder {
    /// Starts recording into `config.directory`; files are named
    /// `<prefix>-<unix ns>-<pid>-<part>.mcap`: two gateways, or two starts
    /// in one second, never pick the same name (and the signal crate
    /// creates each file exclusively, so a collision would be an error, not
    /// an overwrite).
    pub fn start(config: &RecordingConfig, prefix: &str) -> Result<SessionRecorder, RecordError> {
        let stamp = format!("{}-{}", crate::clock::wall_ns(), std::process::id());
        // The layout, chunking, crash-safe flushing and rotation are the
        // signal crate's; this type only moves the writing off the loop.
        let recorder = RotatingRecorder::new(
            &config.directory,
            &format!("{prefix}-{stamp}"),
            RecorderOptions {
                flush_interval_ns: config.flush_interval.as_nanos() as u64,
                mode: config.mode,
                ..RecorderOptions::default()
            },
            RotationPolicy {
                max_bytes: Some(config.rotate_size_bytes),
                max_duration_ns: Some(config.rotate_interval.as_nanos() as u64),
            },
        )?;
        let (tx, rx) = std::sync::mpsc::sync_channel(config.queue_capacity);
        let flush_interval = config.flush_interval;
        let failed = Arc::new(AtomicBool::new(false));
        let failure = Arc::new(Mutex::new(None));
        let (thread_failed, thread_failure) = (failed.clone(), failure.clone());
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                let result = write_loop(&rx, flush_interval, recorder);
                if let Err(e) = &result {
                    tracing::error!("recording failed, later records are dropped: {e}");
                    if let Ok(mut slot) = thread_failure.lock() {
                        *slot = Some(e.to_string());
                    }
                    thread_failed.store(true, Ordering::Release);
                }
                result
            })
            .map_err(|source| RecordError::Create {
                path: config.directory.clone(),
                source,
            })?;
        Ok(SessionRecorder {
            tx: Some(tx),
            dropped: Arc::new(AtomicU64::new(0)),
            failed,
            failure,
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
    pub fn event(&self, log_ns: u64, value: serde_json::Value) {
        self.send(Record::Json {
            stats: false,
            log_ns,
            value,
        });
    }

    /// Records a JSON stats snapshot on `/stats`.
    pub fn stats(&self, log_ns: u64, value: serde_json::Value) {
        self.send(Record::Json {
            stats: true,
            log_ns,
            value,
        });
    }

    /// Records dropped because the queue was full or the writer had failed.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// The writer's error, once it has failed (it records nothing after).
    pub fn failure(&self) -> Option<String> {
        if !self.failed.load(Ordering::Acquire) {
            return None;
        }
        self.failure.lock().ok().and_then(|f| f.clone())
    }

    /// Drains the queue, finishes the file and returns the files written.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, RecordError> {
        self.tx = None;
        match self.thread.take() {
            Some(t) => t.join().unwrap_or(Err(RecordError::Panicked)),
            None => Ok(Vec::new()),
        }
    }
}

impl Drop for SessionRecorder {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Writes records until the loop hangs up. Besides the recorder's own
/// flush by log time, an idle stream is flushed by the clock, so a crash
/// loses at most `flush_interval` either way.
fn write_loop(
    rx: &Receiver<Record>,
    flush_interval: Duration,
    mut recorder: RotatingRecorder,
) -> Result<Vec<PathBuf>, RecordError> {
    let mut last_flush = Instant::now();
    let tick = (flush_interval / 4).max(Duration::from_millis(10));
    loop {
        match rx.recv_timeout(tick) {
            Ok(Record::Sample {
                topic,
                log_ns,
                sample,
            }) => recorder.write_sample(topic, log_ns, &sample)?,
            Ok(Record::Json {
                stats: true,
                log_ns,
                value,
            }) => recorder.write_stats(log_ns, &value)?,
            Ok(Record::Json {
                stats: false,
                log_ns,
                value,
            }) => recorder.write_event(log_ns, &value)?,
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        if last_flush.elapsed() >= flush_interval {
            recorder.flush()?;
            last_flush = Instant::now();
        }
    }
    Ok(recorder.finish()?)
}
