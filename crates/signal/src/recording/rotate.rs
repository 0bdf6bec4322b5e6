//! A recorder that rolls over to a new file by size or duration.

use std::path::{Path, PathBuf};

use super::{Recorder, RecorderOptions, RecordingError, SampleTopic};
use crate::wire::Sample;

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
/// recording with its own schema and channels, created exclusively (a
/// name that exists is an error, never an overwrite) and synced to disk
/// when it is closed.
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
            recorder.finish_synced()?;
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
