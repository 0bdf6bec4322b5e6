//! The service manager's side of the gateway: systemd's notification
//! protocol (`Type=notify`, `deploy/gatewayd.service`) through the
//! `sd-notify` crate. Outside systemd (`NOTIFY_SOCKET` unset) every call
//! does nothing.
//!
//! - `READY=1` once the iceoryx2 services are up and the predictors (bundles
//!   loaded, golden cases replayed) built, so that units ordered after the
//!   gateway start against a serving gateway;
//! - `WATCHDOG=1` from the forwarding loop's housekeeping at half the
//!   `WatchdogSec` interval: a loop that is stuck stops pinging and systemd
//!   restarts the service;
//! - `RELOADING=1` (with the monotonic time systemd requires) on SIGHUP, and
//!   `READY=1` again when the new predictors serve or the reload failed;
//! - `STOPPING=1` when the loop ends.

use std::time::Duration;

use sd_notify::NotifyState;

/// Notifications to the service manager, and the watchdog's schedule.
#[derive(Debug)]
pub(crate) struct ServiceManager {
    /// Ping period (half of `WATCHDOG_USEC`); `None` without a watchdog.
    watchdog_ns: Option<u64>,
    next_ping_ns: u64,
    /// Notifications that failed: logged at the first and at powers of two,
    /// so that a watchdog pinging a vanished manager cannot flood the log.
    failures: std::cell::Cell<u64>,
}

impl ServiceManager {
    /// Reads `WATCHDOG_USEC` (set by systemd for this process only).
    pub(crate) fn from_env() -> ServiceManager {
        ServiceManager {
            watchdog_ns: sd_notify::watchdog_enabled()
                .map(|d: Duration| (d.as_nanos() as u64 / 2).max(1)),
            next_ping_ns: 0,
            failures: std::cell::Cell::new(0),
        }
    }

    fn send(&self, state: &[NotifyState<'_>]) {
        // The manager going away must not stop the gateway: logged, not fatal.
        if let Err(e) = sd_notify::notify(state) {
            let n = self.failures.get() + 1;
            self.failures.set(n);
            if n.is_power_of_two() {
                tracing::warn!(failures = n, "cannot notify the service manager: {e}");
            }
        }
    }

    /// The gateway serves.
    pub(crate) fn ready(&self) {
        self.send(&[NotifyState::Ready]);
    }

    /// A reload began.
    pub(crate) fn reloading(&self) {
        match NotifyState::monotonic_usec_now() {
            Ok(now) => self.send(&[NotifyState::Reloading, now]),
            Err(e) => tracing::warn!("cannot read the monotonic clock for RELOADING=1: {e}"),
        }
    }

    /// The loop is ending.
    pub(crate) fn stopping(&self) {
        self.send(&[NotifyState::Stopping]);
    }

    /// Pings the watchdog if a ping is due at `now_ns`.
    pub(crate) fn tick(&mut self, now_ns: u64) {
        let Some(period) = self.watchdog_ns else {
            return;
        };
        if now_ns >= self.next_ping_ns {
            self.next_ping_ns = now_ns.saturating_add(period);
            self.send(&[NotifyState::Watchdog]);
        }
    }
}
