//! A predictor on a thread of its own: the wrapped predictor's work (a
//! network run, a GP solve) leaves the caller's thread, and a prediction at
//! a deadline is a copy of what that thread computed ahead.
//!
//! # Why it is still the same predictor
//!
//! Every call that changes the history (`observe`, `predict_next`,
//! `correct`, `reset`) goes to the thread through a bounded queue, in
//! order, and the thread makes it on the wrapped predictor, so that the
//! wrapped predictor's history is the one it would have on the caller's
//! thread. When the queue is empty, the thread prepares and forecasts the
//! next sample. `prepare` runs first, then `forecast(1)`, which by the
//! trait's contract equals the next `predict_next`. It posts the forecast,
//! tagged with how many calls it had applied.
//!
//! `predict_next(seq)` returns the posted forecast when it is for `seq` and
//! no call has been queued since. Otherwise the thread is still computing
//! (or stuck), and a zero-order hold that the caller's thread keeps in step
//! answers instead: the sample goes out flagged [`PredictorId::Zoh`], and the
//! miss is counted ([`Predictor::late_predictions`]). Either way the thread
//! then makes the same `predict_next(seq)`. Its history holds its own
//! prediction, which a late truth corrects as on one thread.
//!
//! Calls wait in the caller's thread until [`Predictor::flush`] queues them
//! (or a prediction needs the thread's state), because queueing wakes the
//! thread, a system call: the gateway flushes once it has published.
//!
//! Errors: the caller's thread refuses what every predictor refuses (values
//! that are not finite, a call out of sequence) before anything is queued.
//! A prediction the wrapped predictor could not make is returned as its
//! error when the forecast was current, as on one thread. A correction it
//! cannot place is found on its thread and changes nothing there.
//!
//! The caller never waits. It does not lock the posted forecast when the
//! thread holds it (a `try_lock`), and it does not block on the queue: a
//! call that does not fit a full queue is dropped and counted. Predictions
//! then come from the hold until a `reset` gets through, and the thread
//! starts again from the next sample.
//!
//! The standard library's channel and mutex are enough here: one producer,
//! one consumer, a few hundred bytes per call.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tactile_signal::{MAX_CHANNELS, PredictorId};

use crate::error::{BuildError, PredictError};
use crate::extrapolate::{DEFAULT_RESIDUAL_WINDOW, ZeroOrderHold};
use crate::history::{check_outputs, check_sample};
use crate::predict::{OutputRejections, Predictor};

/// Calls the queue holds: four seconds of samples at 1 kHz.
pub const QUEUE_CAPACITY: usize = 4096;

/// Calls held back for the next [`Predictor::flush`] at most; a caller that
/// never flushes still has them sent in batches of this many.
const DEFERRED_CAPACITY: usize = 64;

/// One history-changing call, as the caller made it.
#[derive(Debug, Clone, Copy)]
enum Call {
    Observe {
        seq: u64,
        values: [f64; MAX_CHANNELS],
    },
    Predict {
        seq: u64,
    },
    Correct {
        seq: u64,
        values: [f64; MAX_CHANNELS],
    },
    Reset,
}

/// Where the thread's predictor stands: the sample after its history.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Next {
    /// No history (new, or reset): its forecast is its answer to any call.
    Empty,
    /// This sample comes next.
    At(u64),
    /// A prediction it could not make left a hole: it restarts at the
    /// next real sample, and the hold answers until then.
    OutOfStep,
}

impl Next {
    fn after(seq: u64) -> Next {
        seq.checked_add(1).map_or(Next::OutOfStep, Next::At)
    }
}

/// What the thread last computed: its forecast of sample `next` after
/// `applied` calls.
#[derive(Debug)]
struct Posted {
    applied: u64,
    next: Next,
    result: Result<(), PredictError>,
    mean: [f64; MAX_CHANNELS],
    variance: [f64; MAX_CHANNELS],
    id: PredictorId,
    rejections: OutputRejections,
}

/// A [`Predictor`] that runs another on a thread of its own (see the
/// module documentation).
pub struct ThreadedPredictor {
    calls: SyncSender<Call>,
    posted: Arc<Mutex<Posted>>,
    handle: Option<JoinHandle<()>>,
    hold: ZeroOrderHold,
    channels: usize,
    /// Calls accepted by the queue.
    issued: u64,
    /// The sequence number after the caller's history, if it has one.
    next: Option<u64>,
    id: PredictorId,
    rejections: OutputRejections,
    late: u64,
    dropped: u64,
    /// A call was dropped: the thread's history is not the caller's until a
    /// reset gets through.
    out_of_step: bool,
    /// Calls made since the last flush, not queued yet.
    deferred: Vec<Call>,
    hold_mean: [f64; MAX_CHANNELS],
    hold_variance: [f64; MAX_CHANNELS],
}

impl std::fmt::Debug for ThreadedPredictor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ThreadedPredictor")
            .field("id", &self.id)
            .field("issued", &self.issued)
            .field("late", &self.late)
            .field("dropped", &self.dropped)
            .finish_non_exhaustive()
    }
}

impl ThreadedPredictor {
    /// Moves `inner` to a new thread named `name`. The thread inherits the
    /// caller's CPU affinity.
    pub fn spawn(inner: Box<dyn Predictor>, name: &str) -> Result<ThreadedPredictor, BuildError> {
        let channels = inner.channels();
        let hold = ZeroOrderHold::new(channels, DEFAULT_RESIDUAL_WINDOW)?;
        let id = inner.id();
        let posted = Arc::new(Mutex::new(Posted {
            applied: 0,
            next: Next::OutOfStep,
            result: Ok(()),
            mean: [0.0; MAX_CHANNELS],
            variance: [0.0; MAX_CHANNELS],
            id,
            rejections: inner.output_rejections(),
        }));
        let (calls, queue) = sync_channel(QUEUE_CAPACITY);
        let shared = Arc::clone(&posted);
        let handle = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || work(inner, &queue, &shared))
            .map_err(|e| BuildError::Config {
                field: "predictor-thread".into(),
                message: format!("cannot start the predictor thread: {e}"),
            })?;
        Ok(ThreadedPredictor {
            calls,
            posted,
            handle: Some(handle),
            hold,
            channels,
            issued: 0,
            next: None,
            id,
            rejections: OutputRejections::default(),
            late: 0,
            dropped: 0,
            out_of_step: false,
            deferred: Vec::with_capacity(DEFERRED_CAPACITY),
            hold_mean: [0.0; MAX_CHANNELS],
            hold_variance: [0.0; MAX_CHANNELS],
        })
    }

    /// Calls dropped because the queue was full (or the thread gone).
    pub fn dropped_calls(&self) -> u64 {
        self.dropped
    }

    /// Waits until the thread has applied every call queued so far and
    /// posted its forecast, or `timeout` passes; whether it caught up. For
    /// tests and tools that want a deterministic run; the gateway never waits.
    pub fn wait_caught_up(&mut self, timeout: Duration) -> bool {
        self.flush();
        let end = Instant::now() + timeout;
        loop {
            if lock(&self.posted).is_some_and(|p| p.applied == self.issued) {
                return true;
            }
            if Instant::now() >= end {
                return false;
            }
            std::thread::sleep(Duration::from_micros(50));
        }
    }

    /// Holds `call` back until the next flush (sent at once when the
    /// batch is full): queueing wakes the thread, which the caller does
    /// once it has published.
    fn send(&mut self, call: Call) {
        if self.deferred.len() == DEFERRED_CAPACITY {
            self.flush();
        }
        self.deferred.push(call);
    }

    fn push(&mut self, call: Call) {
        if self.out_of_step && !matches!(call, Call::Reset) {
            // The thread restarts from here; what it missed is gone.
            self.push(Call::Reset);
            if self.out_of_step {
                self.dropped += 1;
                return;
            }
        }
        match self.calls.try_send(call) {
            Ok(()) => {
                self.issued += 1;
                if matches!(call, Call::Reset) {
                    self.out_of_step = false;
                }
            }
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.dropped += 1;
                self.out_of_step = true;
            }
        }
    }

    /// The posted forecast of `seq`, if it is current: copied into `mean`
    /// and `variance`, its id kept. `None` when the thread is behind.
    fn take_posted(
        &mut self,
        seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Option<Result<(), PredictError>> {
        let p = lock(&self.posted)?;
        self.rejections = p.rejections;
        let current = match p.next {
            // Empty on both sides: its answer (most likely, that it needs
            // history). Restarted while the caller's hold has history: the
            // hold answers until the thread has some again.
            Next::Empty => self.next.is_none(),
            Next::At(next) => next == seq,
            Next::OutOfStep => false,
        };
        if self.out_of_step || p.applied != self.issued || !current {
            return None;
        }
        let n = self.channels;
        if p.result.is_ok() {
            mean[..n].copy_from_slice(&p.mean[..n]);
            variance[..n].copy_from_slice(&p.variance[..n]);
            self.id = p.id;
        }
        Some(p.result)
    }
}

/// The posted forecast, unless the thread holds it right now (or died
/// holding it).
fn lock(posted: &Mutex<Posted>) -> Option<std::sync::MutexGuard<'_, Posted>> {
    posted.try_lock().ok()
}

fn values_of(values: &[f64]) -> [f64; MAX_CHANNELS] {
    let mut out = [0.0; MAX_CHANNELS];
    out[..values.len()].copy_from_slice(values);
    out
}

/// The thread: applies the calls in order and, whenever the queue is empty,
/// posts the forecast of the next sample.
fn work(mut inner: Box<dyn Predictor>, queue: &Receiver<Call>, posted: &Mutex<Posted>) {
    let n = inner.channels();
    let (mut mean, mut variance) = ([0.0; MAX_CHANNELS], [0.0; MAX_CHANNELS]);
    let mut applied = 0u64;
    let mut next = Next::Empty;
    while let Ok(first) = queue.recv() {
        let mut call = Some(first);
        while let Some(c) = call {
            next = apply(inner.as_mut(), c, next, &mut mean, &mut variance);
            applied += 1;
            call = queue.try_recv().ok();
        }
        // An error of `prepare` is the one the forecast returns.
        let _ = inner.prepare();
        let result = inner.forecast(1, &mut mean[..n], &mut variance[..n]);
        let Ok(mut p) = posted.lock() else { return };
        *p = Posted {
            applied,
            next,
            result,
            mean,
            variance,
            id: inner.id(),
            rejections: inner.output_rejections(),
        };
    }
}

/// Makes `call` on `inner` and returns where it stands after it.
fn apply(
    inner: &mut dyn Predictor,
    call: Call,
    next: Next,
    mean: &mut [f64; MAX_CHANNELS],
    variance: &mut [f64; MAX_CHANNELS],
) -> Next {
    let n = inner.channels();
    match call {
        Call::Observe { seq, values } => {
            // As the gateway does on one thread: a history that fell out of
            // step (a prediction it could not make) restarts here.
            let observed = inner.observe(seq, &values[..n]).or_else(|_| {
                inner.reset();
                inner.observe(seq, &values[..n])
            });
            match observed {
                Ok(()) => Next::after(seq),
                Err(_) => Next::Empty,
            }
        }
        Call::Predict { seq } => {
            match inner.predict_next(seq, &mut mean[..n], &mut variance[..n]) {
                Ok(()) => Next::after(seq),
                Err(_) => Next::OutOfStep,
            }
        }
        Call::Correct { seq, values } => {
            // A correction the predictor cannot place changes nothing.
            let _ = inner.correct(seq, &values[..n]);
            next
        }
        Call::Reset => {
            inner.reset();
            Next::Empty
        }
    }
}

impl Predictor for ThreadedPredictor {
    fn id(&self) -> PredictorId {
        self.id
    }

    fn channels(&self) -> usize {
        self.channels
    }

    fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        // The hold checks the call as every predictor does; a refused call
        // never reaches the thread.
        self.hold.observe(seq, values)?;
        self.next = seq.checked_add(1);
        self.send(Call::Observe {
            seq,
            values: values_of(values),
        });
        Ok(())
    }

    fn predict_next(
        &mut self,
        seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let n = self.channels;
        check_outputs(mean, variance, n)?;
        self.flush();
        let posted = self.take_posted(seq, mean, variance);
        let (hm, hv) = (&mut self.hold_mean[..n], &mut self.hold_variance[..n]);
        match posted {
            // The thread's forecast is current, so `seq` follows both
            // histories; the hold follows along (an empty hold cannot, and
            // needs not: it restarts at the next real sample).
            Some(Ok(())) => match self.hold.predict_next(seq, hm, hv) {
                Ok(()) | Err(PredictError::NotEnoughHistory { .. }) => {}
                Err(e) => return Err(e),
            },
            // The wrapped predictor's own error, as on one thread: neither
            // history holds `seq`.
            Some(Err(e)) => return Err(e),
            None => {
                // The hold refuses a call out of sequence as every predictor does.
                self.hold.predict_next(seq, hm, hv)?;
                mean[..n].copy_from_slice(hm);
                variance[..n].copy_from_slice(hv);
                self.id = PredictorId::Zoh;
                self.late += 1;
            }
        }
        self.next = seq.checked_add(1);
        self.send(Call::Predict { seq });
        Ok(())
    }

    fn forecast(
        &mut self,
        steps: usize,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        // The thread's forecast when it is current and one step is asked
        // for; otherwise the hold's (the caller's thread runs no network).
        self.flush();
        if steps == 1
            && let Some(seq) = self.next
            && let Some(result) = self.take_posted(seq, mean, variance)
        {
            return result;
        }
        self.hold.forecast(steps, mean, variance)
    }

    fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        check_sample(self.channels, seq, values)?;
        // Whether `seq` is a prediction the wrapped predictor still holds
        // is for its thread to find (the hold keeps a history of another
        // length); a correction it cannot place changes nothing there.
        let _ = self.hold.correct(seq, values);
        self.send(Call::Correct {
            seq,
            values: values_of(values),
        });
        Ok(())
    }

    fn output_rejections(&self) -> OutputRejections {
        self.rejections
    }

    fn late_predictions(&self) -> u64 {
        self.late
    }

    fn flush(&mut self) {
        let mut calls = std::mem::take(&mut self.deferred);
        for call in calls.drain(..) {
            self.push(call);
        }
        self.deferred = calls;
    }

    fn reset(&mut self) {
        self.hold.reset();
        self.next = None;
        self.send(Call::Reset);
    }
}

impl Drop for ThreadedPredictor {
    fn drop(&mut self) {
        // Closing the queue ends the thread after its current call.
        let (closed, _) = sync_channel(0);
        self.calls = closed;
        if let Some(handle) = self.handle.take() {
            let _ = handle.join();
        }
    }
}
