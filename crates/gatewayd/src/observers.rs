//! What watches a session beside the peers: the recording and the live
//! view. The loop hands each record to both through one call, and each
//! takes it without blocking: a bounded queue ([`Handoff`]) to a thread of
//! its own, where the file is written or the viewers are served.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

use tactile_signal::{Sample, SampleTopic};

use crate::events::EventRecord;
use crate::live::LiveView;
use crate::record::SessionRecorder;

/// One record for an observer's thread.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // Samples dominate; boxing them would allocate per record.
pub(crate) enum Observed {
    /// A sample on a sample topic at wall time `log_ns`.
    Sample {
        topic: SampleTopic,
        log_ns: u64,
        sample: Sample,
    },
    /// An `/events` record.
    Event {
        log_ns: u64,
        value: serde_json::Value,
    },
    /// A `/stats` snapshot.
    Stats {
        log_ns: u64,
        value: serde_json::Value,
    },
}

/// The loop's end of the queue to an observer's thread: a full queue, or a
/// thread that has gone, drops the record and counts it, so the stream never
/// waits for a disk or a viewer.
#[derive(Debug)]
pub(crate) struct Handoff {
    tx: Option<SyncSender<Observed>>,
    dropped: Arc<AtomicU64>,
}

impl Handoff {
    /// A queue of `capacity` records and the thread's end of it.
    pub(crate) fn new(capacity: usize) -> (Handoff, Receiver<Observed>) {
        let (tx, rx) = std::sync::mpsc::sync_channel(capacity);
        let handoff = Handoff {
            tx: Some(tx),
            dropped: Arc::new(AtomicU64::new(0)),
        };
        (handoff, rx)
    }

    pub(crate) fn send(&self, record: Observed) {
        if let Some(tx) = &self.tx
            && let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) = tx.try_send(record)
        {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Records dropped so far.
    pub(crate) fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Hangs up: the thread ends once it has taken what is queued.
    pub(crate) fn close(&mut self) {
        self.tx = None;
    }
}

/// The session's observers, either or both absent.
#[derive(Debug, Default)]
pub(crate) struct Observers {
    pub(crate) recording: Option<SessionRecorder>,
    pub(crate) live: Option<LiveView>,
}

impl Observers {
    /// A sample on `topic` at wall time `log_ns` (the live view decimates).
    pub(crate) fn sample(&self, topic: SampleTopic, log_ns: u64, sample: &Sample) {
        if self.is_empty() {
            return;
        }
        let record = Observed::Sample {
            topic,
            log_ns,
            sample: *sample,
        };
        if let Some(l) = &self.live
            && l.takes(topic, log_ns)
        {
            l.send(record.clone());
        }
        if let Some(r) = &self.recording {
            r.send(record);
        }
    }

    /// An `/events` record.
    pub(crate) fn event(&self, event: &EventRecord) {
        if !self.is_empty() {
            self.json(Observed::Event {
                log_ns: event.t_ns,
                value: event.to_json(),
            });
        }
    }

    /// A `/stats` snapshot, serialised only when someone takes it.
    pub(crate) fn stats(&self, log_ns: u64, snapshot: &impl serde::Serialize) {
        if !self.is_empty() {
            self.json(Observed::Stats {
                log_ns,
                value: serde_json::to_value(snapshot).unwrap_or_default(),
            });
        }
    }

    fn is_empty(&self) -> bool {
        self.recording.is_none() && self.live.is_none()
    }

    fn json(&self, record: Observed) {
        if let Some(l) = &self.live {
            l.send(record.clone());
        }
        if let Some(r) = &self.recording {
            r.send(record);
        }
    }
}
