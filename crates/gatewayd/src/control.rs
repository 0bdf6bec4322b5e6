//! Requests into the running gateway from outside its loop.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::gateway::GatewayError;

/// Requests from outside the loop: stop, and reload the predictors.
///
/// SIGINT and SIGTERM are caught by iceoryx2 itself (its handler is installed
/// lazily by the library and would replace any other), and the loop polls
/// them through `Node::wait`; SIGHUP, which iceoryx2 leaves alone, sets the
/// reload flag through signal-hook.
#[derive(Debug, Clone, Default)]
pub struct Control {
    pub(crate) stop: Arc<AtomicBool>,
    pub(crate) reload: Arc<AtomicBool>,
}

impl Control {
    /// Fresh flags.
    pub fn new() -> Control {
        Control::default()
    }

    /// Routes SIGHUP to [`Control::request_reload`].
    pub fn install_sighup(&self) -> Result<(), GatewayError> {
        signal_hook::flag::register(signal_hook::consts::SIGHUP, self.reload.clone())
            .map(|_| ())
            .map_err(|source| GatewayError::Signal {
                signal: "SIGHUP",
                source,
            })
    }

    /// Asks the loop to finish.
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    /// Asks the loop to rebuild its predictors (bundles re-read from disk).
    pub fn request_reload(&self) {
        self.reload.store(true, Ordering::Relaxed);
    }

    /// A handle that can stop the loop from another thread.
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        self.stop.clone()
    }
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitReason {
    /// SIGTERM or SIGINT.
    Signal,
    /// [`Control::request_stop`].
    Requested,
}
