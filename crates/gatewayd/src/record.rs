use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::config::RecordingConfig;
use crate::events::EventRecord;
use crate::metrics::StatsSnapshot;
use crate::observers::{Handoff, Observed};
pub use tactile_signal::SampleTopic;
use tactile_signal::{
    JsonSchema, RecorderOptions, RecordingError, RotatingRecorder, RotationPolicy,
};

/// Schema name of the `/events` records ([`EventRecord`]).
pub const EVENTS_SCHEMA: &str = "tactile.GatewayEvent.v1";
/// Schema name of the `/stats` records ([`StatsSnapshot`]).
pub const STATS_SCHEMA: &str = "tactile.StatsSnapshot.v1";

/// The JSON Schema of `T` under `name`, derived from the type the gateway
/// serialises, so the schema cannot drift from the records.
pub fn json_schema<T: schemars::JsonSchema>(name: &str) -> JsonSchema {
    JsonSchema {
        name: name.to_owned(),
        schema: schemars::schema_for!(T).to_value().to_string(),
    }
}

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

/// Records a session to MCAP on a writer thread, so that compression and
/// disk I/O never block the forwarding loop. The loop hands records over a
/// bounded queue; when the queue is full, or the writer has failed (a full
/// disk, an I/O error), the record is dropped and counted rather than stall
/// the stream. A failure is logged by the writer thread the moment it
/// happens and stays visible through [`SessionRecorder::failure`].
#[derive(Debug)]
pub struct SessionRecorder {
    handoff: Handoff,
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
    /// `channel_names` are the operator's then the robot's, for a viewer's labels.
    pub fn start(
        config: &RecordingConfig,
        prefix: &str,
        channel_names: [Vec<String>; 2],
    ) -> Result<SessionRecorder, RecordError> {
        let stamp = format!("{}-{}", crate::clock::wall_ns(), std::process::id());
        // The layout, chunking, crash-safe flushing and rotation are the
        // signal crate's; this type only moves the writing off the loop.
        let recorder = RotatingRecorder::new(
            &config.directory,
            &format!("{prefix}-{stamp}"),
            RecorderOptions {
                flush_interval_ns: config.flush_interval.as_nanos() as u64,
                mode: config.mode,
                channel_names,
                events_schema: Some(json_schema::<EventRecord>(EVENTS_SCHEMA)),
                stats_schema: Some(json_schema::<StatsSnapshot>(STATS_SCHEMA)),
                ..RecorderOptions::default()
            },
            RotationPolicy {
                max_bytes: Some(config.rotate_size_bytes),
                max_duration_ns: Some(config.rotate_interval.as_nanos() as u64),
            },
        )?;
        let (handoff, rx) = Handoff::new(config.queue_capacity);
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
            handoff,
            failed,
            failure,
            thread: Some(thread),
        })
    }

    /// Queues a record for the writer thread.
    pub(crate) fn send(&self, record: Observed) {
        self.handoff.send(record);
    }

    /// Records dropped because the queue was full or the writer had failed.
    pub fn dropped(&self) -> u64 {
        self.handoff.dropped()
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
        self.handoff.close();
        match self.thread.take() {
            Some(t) => t.join().unwrap_or(Err(RecordError::Panicked)),
            None => Ok(Vec::new()),
        }
    }
}

impl Drop for SessionRecorder {
    fn drop(&mut self) {
        self.handoff.close();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Writes records until the loop hangs up. Besides the recorder's own
/// flush by log time, an idle stream is flushed by the clock, so a crash
/// loses at most `flush_interval` either way.
fn write_loop(
    rx: &Receiver<Observed>,
    flush_interval: Duration,
    mut recorder: RotatingRecorder,
) -> Result<Vec<PathBuf>, RecordError> {
    let mut last_flush = Instant::now();
    let tick = (flush_interval / 4).max(Duration::from_millis(10));
    loop {
        match rx.recv_timeout(tick) {
            Ok(Observed::Sample {
                topic,
                log_ns,
                sample,
            }) => recorder.write_sample(topic, log_ns, &sample)?,
            Ok(Observed::Stats { log_ns, value }) => recorder.write_stats(log_ns, &value)?,
            Ok(Observed::Event { log_ns, value }) => recorder.write_event(log_ns, &value)?,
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
