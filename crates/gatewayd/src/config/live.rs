//! Validation of `[live]`: the Foxglove WebSocket server of the live view.

use std::net::SocketAddr;

use super::ConfigError;
use super::raw::RawLive;
use super::resolve::Resolver;

/// The live view: the recording's channels served over the Foxglove
/// WebSocket protocol, the sample topics decimated.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveConfig {
    /// Where the server listens (loopback unless `allow-remote`).
    pub listen: SocketAddr,
    /// Samples per second and sample topic sent to viewers, at most.
    pub rate_hz: f64,
    /// Records buffered between the forwarding loop and the server's
    /// thread; a full queue drops (and counts) rather than wait.
    pub queue_capacity: usize,
}

/// Rates a viewer can use: one sample a second up to every sample.
const RATE_HZ: std::ops::RangeInclusive<f64> = 1.0..=1000.0;
const QUEUE: std::ops::RangeInclusive<usize> = 16..=65536;

impl Resolver<'_> {
    pub(super) fn live(&self, raw: &Option<RawLive>) -> Result<Option<LiveConfig>, ConfigError> {
        let Some(raw) = raw else { return Ok(None) };
        let listen: SocketAddr = raw.listen.parse().map_err(|e| {
            self.invalid(
                "live.listen",
                format!("`{}` is not an address:port ({e})", raw.listen),
            )
        })?;
        if !listen.ip().is_loopback() && !raw.allow_remote {
            return Err(self.invalid(
                "live.listen",
                format!(
                    "`{listen}` is not a loopback address; the Foxglove WebSocket protocol has no \
                     authentication or encryption, so anyone who reaches the port sees the \
                     streams (set `allow-remote = true` to serve it anyway)"
                ),
            ));
        }
        if !RATE_HZ.contains(&raw.rate_hz) {
            return Err(self.invalid(
                "live.rate-hz",
                format!(
                    "must be within 1..=1000 samples per second, got {}",
                    raw.rate_hz
                ),
            ));
        }
        if !QUEUE.contains(&raw.queue_capacity) {
            return Err(self.invalid(
                "live.queue-capacity",
                format!("must be within 16..=65536, got {}", raw.queue_capacity),
            ));
        }
        Ok(Some(LiveConfig {
            listen,
            rate_hz: raw.rate_hz,
            queue_capacity: raw.queue_capacity,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{MINIMAL, field_of, parse};

    fn with_live(lines: &str) -> String {
        format!("{MINIMAL}\n[live]\n{lines}\n")
    }

    #[test]
    fn the_live_view_is_off_unless_configured_and_loopback_by_default() {
        assert_eq!(parse(MINIMAL).expect("valid").live, None);
        let live = parse(&with_live("listen = \"127.0.0.1:8765\""))
            .expect("valid")
            .live
            .expect("on");
        assert_eq!(live.listen, "127.0.0.1:8765".parse().unwrap());
        assert_eq!((live.rate_hz, live.queue_capacity), (50.0, 1024));
        let remote = parse(&with_live("listen = \"0.0.0.0:8765\"\nallow-remote = true"));
        assert!(remote.expect("allowed").live.is_some());
    }

    #[test]
    fn each_bad_live_setting_is_refused_by_name() {
        for (lines, field) in [
            ("listen = \"0.0.0.0:8765\"", "live.listen"),
            ("listen = \"[::]:8765\"", "live.listen"),
            ("listen = \"localhost\"", "live.listen"),
            ("listen = \"127.0.0.1:8765\"\nrate-hz = 0", "live.rate-hz"),
            ("listen = \"127.0.0.1:8765\"\nrate-hz = nan", "live.rate-hz"),
            (
                "listen = \"127.0.0.1:8765\"\nrate-hz = 1001",
                "live.rate-hz",
            ),
            (
                "listen = \"127.0.0.1:8765\"\nqueue-capacity = 0",
                "live.queue-capacity",
            ),
            (
                "listen = \"127.0.0.1:8765\"\nqueue-capacity = 18446744073709551615",
                "live.queue-capacity",
            ),
        ] {
            assert_eq!(field_of(&with_live(lines)), field, "{lines}");
        }
        // A missing address and an unknown key are parse errors naming the key.
        for lines in ["rate-hz = 10", "listen = \"127.0.0.1:1\"\nport = 2"] {
            let err = parse(&with_live(lines)).unwrap_err().to_string();
            assert!(err.contains("listen") || err.contains("port"), "{err}");
        }
    }
}
