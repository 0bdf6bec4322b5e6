//! The network leg between the operator's site and the robot's, on Zenoh.
//!
//! Each site runs a gateway beside its local peer on iceoryx2. A direction
//! is predicted at its receiving edge: the other site's samples arrive here
//! over Zenoh and enter the same direction logic as an iceoryx2 input (the
//! same validation, deadlines, substitutes and safety hold), while this
//! site's samples are relayed onto Zenoh as they arrive, unpredicted.
//!
//! On the wire a sample is its 288 little-endian bytes
//! ([`Sample::to_le_bytes`]), encoding `application/octet-stream;tactile.Sample.v1`.
//! Its attachment names the sending gateway's Zenoh session (its id as
//! text, as that gateway logs it at "link open"), so that a second
//! publisher on the key is told apart and counted as one on iceoryx2 is
//! (`publisher_changes`). A payload of any other length or encoding, or
//! without that attachment, is rejected and counted; the direction
//! validates the rest as it validates an iceoryx2 sample. The attachment is
//! an identity, not a credential: only mutual TLS keeps strangers off a
//! link.
//!
//! The two hosts' clocks need not agree. Deadlines come from this host's
//! monotonic clock at arrival (the direction learns the arrival schedule
//! from the arrivals themselves); the sender's `source_time_ns` is only ever
//! compared with the same sender's earlier ones.
//!
//! Presence crosses the link as Zenoh liveliness: the receiving site
//! declares `<key>/consumer` while its local peer subscribes to the
//! stream, and the relaying site holds an iceoryx2 subscriber on the
//! relayed side's output service meanwhile, so that a local peer waiting
//! for the other peer sees it exactly as it would on one host.
//!
//! Each site also announces how its session sends, as the liveliness token
//! `<key>/transport/<low-latency|standard>/<zid>` on the key it relays
//! (`link.low-latency`). Zenoh negotiates its low-latency transport only
//! where both ends ask for it, and a site that asks disables QoS, as Zenoh
//! requires: with the setting at one site only, the link falls back to the
//! standard transport without QoS, on which one direction stopped within
//! 0.5 to 2 s under load here, silently (`docs/performance.md`). Neither
//! site can see the fallback in Zenoh, so the receiving site compares the
//! other's announcement with its own setting and, while they differ,
//! refuses that session's samples, counted (`mismatched`) and logged as an
//! error naming `link.low-latency`: the stream is lost (the safe hold)
//! from the start, not at random minutes in, as a ROS 2 reader refuses a
//! writer of incompatible QoS. A sender that announces nothing (not a
//! gateway) is judged by its samples alone.

use std::cell::{Cell, RefCell};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};

use zenoh::Wait;
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;

use crate::config::LinkConfig;
use crate::metrics::LinkCounters;
use crate::wakeup::Wakeup;
use tactile_signal::{SAMPLE_TYPE_NAME, Sample, Side};

/// The Zenoh runtime the gateway asks for, in `ZENOH_RUNTIME`'s syntax: one
/// tokio worker thread for all of Zenoh (its transmit runtime; receive,
/// acceptor, application and network hand over to it) instead of six
/// threads in five runtimes. A sample that crosses the link then wakes one
/// Zenoh thread at each end instead of two or three (a receive worker waking
/// its sibling, the runtimes handing tasks across), which is about 20 us per
/// hop on a 2-core VM whose wake-ups are dear (`docs/performance.md`). One
/// thread carries the link's traffic (two 1 kHz streams, keep-alives) with
/// room to spare.
pub const ZENOH_RUNTIME: &str =
    "(rx: (handover: tx), acc: (handover: tx), app: (handover: tx), net: (handover: tx))";

/// Asks Zenoh for [`ZENOH_RUNTIME`], unless the environment already names a
/// runtime (`ZENOH_RUNTIME`, Zenoh's own variable, passed through as given).
/// Zenoh reads it once, when it first starts a runtime.
///
/// # Safety
///
/// It writes the process environment: call it before any other thread
/// exists (the first statement of `main`).
#[allow(unsafe_code)]
pub unsafe fn ask_for_one_zenoh_worker() {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        // SAFETY: the caller guarantees no other thread reads the
        // environment meanwhile.
        unsafe { std::env::set_var("ZENOH_RUNTIME", ZENOH_RUNTIME) };
    }
}

/// Whether Zenoh can read the `ZENOH_RUNTIME` of the environment (absent
/// reads as Zenoh's defaults); Zenoh's refusal otherwise. Zenoh parses the
/// variable when it first starts a runtime and panics on one it cannot
/// read, so it is parsed here first, by Zenoh's own parser: a bad value is
/// then an error the gateway reports, not a crash. Call it where
/// [`ask_for_one_zenoh_worker`] is called, before other threads exist: it
/// silences the panic hook meanwhile.
pub fn check_zenoh_runtime() -> Result<(), String> {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let parsed = std::panic::catch_unwind(|| {
        let _ = &*zenoh_runtime::ZRUNTIME_PARAM;
    });
    std::panic::set_hook(hook);
    parsed.map_err(|panic| {
        let why = panic
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
            .unwrap_or_default();
        let value = std::env::var("ZENOH_RUNTIME").unwrap_or_default();
        format!("ZENOH_RUNTIME=`{value}` is not a Zenoh runtime configuration: {why}")
    })
}

/// Failures opening the link, each naming what was being opened.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// The Zenoh session could not be opened (a port in use, a certificate
    /// that cannot be read).
    #[error("cannot open the Zenoh session (listen [{listen}], connect [{connect}]): {message}")]
    Open {
        /// The listen endpoints.
        listen: String,
        /// The connect endpoints.
        connect: String,
        /// Zenoh's diagnosis.
        message: String,
    },
    /// A publisher, subscriber or liveliness token could not be declared.
    #[error("cannot declare the Zenoh {what} on `{key}`: {message}")]
    Declare {
        /// What was declared.
        what: &'static str,
        /// Its key expression.
        key: String,
        /// Zenoh's diagnosis.
        message: String,
    },
    /// The wake-up descriptor of the forwarding loop could not be created.
    #[error("cannot create the link's eventfd: {0}")]
    Wakeup(std::io::Error),
}

/// The encoding every sample carries on the link.
fn sample_encoding() -> Encoding {
    Encoding::APPLICATION_OCTET_STREAM.with_schema(SAMPLE_TYPE_NAME)
}

/// The publisher a site relays its samples on, at `key`. Samples go out at
/// once (no batching), ahead of any other traffic, and are dropped rather
/// than block the forwarding loop when the link is congested: a late sample
/// is one the other site substitutes.
pub fn declare_relay_publisher(
    session: &zenoh::Session,
    key: &str,
) -> zenoh::Result<Publisher<'static>> {
    session
        .declare_publisher(key.to_owned())
        .encoding(sample_encoding())
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
}

/// The Zenoh session that published a sample: its id as text, 1 to 32
/// lowercase hex digits (a Zenoh id is at most 16 bytes).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct RemoteId {
    digits: [u8; 32],
    len: u8,
}

impl RemoteId {
    /// The id an attachment carries; `None` for anything but 1 to 32
    /// lowercase hex digits.
    pub fn parse(bytes: &[u8]) -> Option<RemoteId> {
        let valid = |b: &u8| b.is_ascii_digit() || (b'a'..=b'f').contains(b);
        if bytes.is_empty() || bytes.len() > 32 || !bytes.iter().all(valid) {
            return None;
        }
        let mut digits = [0; 32];
        digits[..bytes.len()].copy_from_slice(bytes);
        Some(RemoteId {
            digits,
            len: bytes.len() as u8,
        })
    }

    /// The id as Zenoh prints it.
    pub fn as_str(&self) -> &str {
        // Checked to be ASCII hex digits by `parse`.
        std::str::from_utf8(&self.digits[..usize::from(self.len)]).unwrap_or("?")
    }
}

impl std::fmt::Display for RemoteId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::fmt::Debug for RemoteId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "RemoteId({})", self.as_str())
    }
}

/// Counters written by Zenoh's receiving thread.
#[derive(Debug, Default)]
struct Inbound {
    received: AtomicU64,
    rejected: AtomicU64,
    dropped: AtomicU64,
    mismatched: AtomicU64,
}

/// The name a site announces for its `link.low-latency`.
fn transport_name(low_latency: bool) -> &'static str {
    if low_latency {
        "low-latency"
    } else {
        "standard"
    }
}

/// Sessions refused at once, at most: a real link has one other site (a
/// session, and its successor while the lease of a dead one runs out), so
/// more is a peer declaring tokens to flood this set, which every sample
/// is checked against. Announcements beyond it are ignored, with a warning.
const MISMATCHED_SESSIONS: usize = 16;

/// The other site's sessions that announced a transport other than this
/// site's, whose samples are refused meanwhile. Written by Zenoh's
/// liveliness callback, read by its receiving thread on every sample: the
/// flag keeps the lock off that path while the set is empty, as it is on
/// every link whose sites agree.
#[derive(Debug, Default)]
struct Mismatched {
    any: AtomicBool,
    sessions: Mutex<Vec<RemoteId>>,
    /// Announcements left out with the set full (warned at powers of two).
    ignored: AtomicU64,
}

impl Mismatched {
    fn refuses(&self, from: &RemoteId) -> bool {
        self.any.load(Ordering::Acquire)
            && self
                .sessions
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .contains(from)
    }

    /// Refuses `session` (`present`, after a Put) or no longer (a Delete).
    /// False where the set is full and `session` was left out.
    fn set(&self, session: RemoteId, present: bool) -> bool {
        let mut sessions = self
            .sessions
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        sessions.retain(|s| *s != session);
        let room = sessions.len() < MISMATCHED_SESSIONS;
        if present && room {
            sessions.push(session);
        }
        self.any.store(!sessions.is_empty(), Ordering::Release);
        room || !present
    }
}

/// A transport announcement's key, `<prefix>/<transport>/<zid>`: the
/// transport's name and the session; `None` for any other key.
fn parse_announcement<'k>(key: &'k str, prefix: &str) -> Option<(&'k str, RemoteId)> {
    let (theirs, zid) = key
        .strip_prefix(prefix)?
        .strip_prefix('/')?
        .split_once('/')?;
    Some((theirs, RemoteId::parse(zid.as_bytes())?))
}

/// The liveliness callback of the other site's transport announcements: a
/// session whose transport differs from `ours` is refused while its token
/// lives.
fn watch_transport(
    sample: &zenoh::sample::Sample,
    prefix: &str,
    ours: &'static str,
    mismatched: &Mismatched,
) {
    let Some((theirs, session)) = parse_announcement(sample.key_expr().as_str(), prefix) else {
        return;
    };
    if theirs == ours {
        return;
    }
    let present = sample.kind() == SampleKind::Put;
    if !mismatched.set(session, present) {
        let ignored = mismatched.ignored.fetch_add(1, Ordering::Relaxed) + 1;
        if ignored.is_power_of_two() {
            tracing::warn!(
                ignored,
                "ignoring the transport announcement of session {session}: \
                 {MISMATCHED_SESSIONS} sessions are refused already"
            );
        }
    } else if present {
        tracing::error!(
            "link.low-latency differs between the sites: the other site's session {session} \
             sends on Zenoh's {theirs} transport, this site on the {ours} one; its samples are \
             refused until both sites set link.low-latency alike (with it at one site only, \
             Zenoh falls back to its standard transport without QoS, on which a direction of \
             the link can stop under load)"
        );
    } else {
        tracing::info!("the other site's session {session} ({theirs} transport) left the link");
    }
}

/// The open link: the inbound stream of the remote side, the relay of the
/// local one, and presence both ways.
pub struct Link {
    remote: Side,
    queue: Receiver<(Sample, RemoteId)>,
    wakeup: Arc<Wakeup>,
    inbound: Arc<Inbound>,
    relay: Publisher<'static>,
    /// This session's id, the attachment of every relayed sample.
    relay_id: ZBytes,
    relayed: Cell<u64>,
    relay_errors: Cell<u64>,
    consumer_key: String,
    consumer_token: RefCell<Option<LivelinessToken>>,
    remote_consumer: Arc<AtomicBool>,
    // Declared for their callbacks; undeclared on drop, before the session.
    _subscriber: Subscriber<()>,
    _presence: Subscriber<()>,
    _transports: Subscriber<()>,
    _transport: LivelinessToken,
    session: zenoh::Session,
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Link")
            .field("remote", &self.remote)
            .field("session", &self.session.zid())
            .finish_non_exhaustive()
    }
}

impl Link {
    /// Opens the session and declares the subscriber of the remote side's
    /// samples, the publisher of the local side's, and the presence watch.
    pub fn open(config: &LinkConfig) -> Result<Link, LinkError> {
        let zconfig = config.zenoh_config().map_err(|message| LinkError::Open {
            listen: config.listen.join(", "),
            connect: config.connect.join(", "),
            message,
        })?;
        let session = zenoh::open(zconfig).wait().map_err(|e| LinkError::Open {
            listen: config.listen.join(", "),
            connect: config.connect.join(", "),
            message: e.to_string(),
        })?;
        let declare = |what: &'static str, key: &str| {
            let key = key.to_owned();
            move |e: zenoh::Error| LinkError::Declare {
                what,
                key,
                message: e.to_string(),
            }
        };
        let remote = config.remote;
        let local = remote.opposite();

        let wakeup = Arc::new(Wakeup::new().map_err(LinkError::Wakeup)?);
        let inbound = Arc::new(Inbound::default());
        let mismatched = Arc::new(Mismatched::default());
        let (tx, queue) = sync_channel(config.queue_capacity);
        let in_key = config.key(remote);
        let subscriber = session
            .declare_subscriber(in_key)
            .callback({
                let (wakeup, inbound) = (wakeup.clone(), inbound.clone());
                let mismatched = mismatched.clone();
                move |sample| receive(&sample, &tx, &wakeup, &inbound, &mismatched)
            })
            .wait()
            .map_err(declare("subscriber", in_key))?;

        // Declared before the relay publishes: the other site knows this
        // one's transport before its first sample.
        let ours = transport_name(config.low_latency);
        let announced = format!("{}/{ours}/{}", config.transport_key(local), session.zid());
        let transport = session
            .liveliness()
            .declare_token(&announced)
            .wait()
            .map_err(declare("liveliness token", &announced))?;
        let prefix = config.transport_key(remote);
        let watched = format!("{prefix}/*/*");
        let transports = session
            .liveliness()
            .declare_subscriber(&watched)
            .history(true)
            .callback(move |sample| watch_transport(&sample, &prefix, ours, &mismatched))
            .wait()
            .map_err(declare("liveliness subscriber", &watched))?;

        let out_key = config.key(local);
        let relay =
            declare_relay_publisher(&session, out_key).map_err(declare("publisher", out_key))?;

        let remote_consumer = Arc::new(AtomicBool::new(false));
        let watched = config.consumer_key(local);
        let presence = session
            .liveliness()
            .declare_subscriber(&watched)
            .history(true)
            .callback({
                let flag = remote_consumer.clone();
                move |sample| flag.store(sample.kind() == SampleKind::Put, Ordering::Relaxed)
            })
            .wait()
            .map_err(declare("liveliness subscriber", &watched))?;
        tracing::info!(
            zid = %session.zid(),
            listen = %config.listen.join(", "),
            connect = %config.connect.join(", "),
            "link open: {} samples arrive on `{in_key}`, {} samples leave on `{out_key}`",
            remote.name(),
            local.name(),
        );
        Ok(Link {
            remote,
            queue,
            wakeup,
            inbound,
            relay,
            relay_id: ZBytes::from(session.zid().to_string()),
            relayed: Cell::new(0),
            relay_errors: Cell::new(0),
            consumer_key: config.consumer_key(remote),
            consumer_token: RefCell::new(None),
            remote_consumer,
            _subscriber: subscriber,
            _presence: presence,
            _transports: transports,
            _transport: transport,
            session,
        })
    }

    /// The side whose samples arrive over the link.
    pub fn remote(&self) -> Side {
        self.remote
    }

    /// The next sample from the other site, in arrival order, and the
    /// session that published it.
    pub fn receive(&self) -> Option<(Sample, RemoteId)> {
        self.queue.try_recv().ok()
    }

    /// Readable while samples wait: attach it to the WaitSet.
    pub fn wakeup(&self) -> &Wakeup {
        &self.wakeup
    }

    /// Sends a local sample to the other site. A refusal is counted, never
    /// waited on: the other site substitutes what does not arrive.
    pub fn relay(&self, sample: &Sample) {
        let put = self.relay.put(sample.to_le_bytes());
        match put.attachment(self.relay_id.clone()).wait() {
            Ok(()) => self.relayed.set(self.relayed.get() + 1),
            Err(e) => {
                let errors = self.relay_errors.get() + 1;
                self.relay_errors.set(errors);
                if errors.is_power_of_two() {
                    tracing::warn!(errors, "link relay refused: {e}");
                }
            }
        }
    }

    /// Tells the other site whether the remote side's stream has a consumer
    /// here (the local peer subscribes to its output service).
    pub fn set_local_consumer(&self, present: bool) {
        let mut token = self.consumer_token.borrow_mut();
        match (present, token.is_some()) {
            (true, false) => {
                match self
                    .session
                    .liveliness()
                    .declare_token(&self.consumer_key)
                    .wait()
                {
                    Ok(t) => *token = Some(t),
                    Err(e) => tracing::warn!("cannot declare `{}`: {e}", self.consumer_key),
                }
            }
            (false, true) => *token = None,
            _ => {}
        }
    }

    /// Whether the other site consumes the stream relayed from here.
    pub fn remote_consumer(&self) -> bool {
        self.remote_consumer.load(Ordering::Relaxed)
    }

    /// What crossed the link so far.
    pub fn counters(&self) -> LinkCounters {
        LinkCounters {
            received: self.inbound.received.load(Ordering::Relaxed),
            rejected: self.inbound.rejected.load(Ordering::Relaxed),
            dropped: self.inbound.dropped.load(Ordering::Relaxed),
            mismatched: self.inbound.mismatched.load(Ordering::Relaxed),
            relayed: self.relayed.get(),
            relay_errors: self.relay_errors.get(),
            remote_consumer: u64::from(self.remote_consumer()),
        }
    }
}

/// Zenoh's receiving thread: decode, queue, wake the loop. Nothing here
/// blocks: a full queue drops the newest sample and counts it.
fn receive(
    sample: &zenoh::sample::Sample,
    queue: &SyncSender<(Sample, RemoteId)>,
    wakeup: &Wakeup,
    counters: &Inbound,
    mismatched: &Mismatched,
) {
    let expected = sample.encoding() == &sample_encoding();
    let decoded = expected
        .then(|| {
            let from = RemoteId::parse(&sample.attachment()?.to_bytes())?;
            Some((
                Sample::from_le_bytes(&sample.payload().to_bytes()).ok()?,
                from,
            ))
        })
        .flatten();
    let Some(decoded) = decoded else {
        counters.rejected.fetch_add(1, Ordering::Relaxed);
        return;
    };
    if mismatched.refuses(&decoded.1) {
        counters.mismatched.fetch_add(1, Ordering::Relaxed);
        return;
    }
    match queue.try_send(decoded) {
        Ok(()) => {
            counters.received.fetch_add(1, Ordering::Relaxed);
            wakeup.notify();
        }
        Err(TrySendError::Full(_)) => {
            counters.dropped.fetch_add(1, Ordering::Relaxed);
        }
        // The gateway is shutting down.
        Err(TrySendError::Disconnected(_)) => {}
    }
}

#[cfg(test)]
mod tests {
    use super::{MISMATCHED_SESSIONS, Mismatched, RemoteId, parse_announcement};

    #[test]
    fn only_a_session_announced_as_mismatched_is_refused_and_only_while_announced() {
        let id = |s: &str| RemoteId::parse(s.as_bytes()).expect("valid");
        let m = Mismatched::default();
        assert!(!m.refuses(&id("a1")));
        m.set(id("a1"), true);
        m.set(id("a1"), true);
        assert!(m.refuses(&id("a1")));
        assert!(!m.refuses(&id("b2")));
        m.set(id("b2"), true);
        m.set(id("a1"), false);
        assert!(!m.refuses(&id("a1")));
        assert!(m.refuses(&id("b2")));
        m.set(id("b2"), false);
        assert!(!m.refuses(&id("b2")));
        assert!(!m.any.load(std::sync::atomic::Ordering::Relaxed));
    }

    #[test]
    fn a_flood_of_announcements_fills_the_mismatch_set_to_its_bound_only() {
        let m = Mismatched::default();
        let ids: Vec<RemoteId> = (0..3 * MISMATCHED_SESSIONS)
            .map(|i| RemoteId::parse(format!("{i:x}").as_bytes()).expect("hex"))
            .collect();
        let taken = ids.iter().filter(|id| m.set(**id, true)).count();
        assert_eq!(taken, MISMATCHED_SESSIONS);
        assert!(m.refuses(&ids[0]));
        assert!(!m.refuses(&ids[MISMATCHED_SESSIONS]));
        // A session leaving makes room; leaving is always taken.
        assert!(m.set(ids[0], false));
        assert!(m.set(ids[MISMATCHED_SESSIONS], true));
        assert!(m.set(ids[2 * MISMATCHED_SESSIONS], false));
    }

    #[test]
    fn only_a_two_chunk_announcement_under_the_prefix_with_a_zenoh_id_is_read() {
        let p = "t/robot/transport";
        let got = parse_announcement("t/robot/transport/low-latency/1f0a", p);
        assert_eq!(
            got.map(|(t, id)| (t, id.to_string())),
            Some(("low-latency", "1f0a".into()))
        );
        for bad in [
            "",
            "t/robot/transport",
            "t/robot/transport/",
            "t/robot/transport/standard",
            "t/robot/transport/standard/",
            "t/robot/transport/standard/NOT-HEX",
            "t/robot/transport/standard/1f/0a",
            "t/robot/transportx/standard/1f0a",
            "t/operator/transport/standard/1f0a",
        ] {
            assert!(parse_announcement(bad, p).is_none(), "{bad}");
        }
        let long = format!("{p}/standard/{}", "a".repeat(33));
        assert!(parse_announcement(&long, p).is_none());
    }

    #[test]
    fn a_remote_id_is_one_to_32_lowercase_hex_digits() {
        let id = RemoteId::parse(b"1f0a").expect("valid");
        assert_eq!(id.to_string(), "1f0a");
        assert_eq!(
            RemoteId::parse(&[b'f'; 32]).map(|i| i.as_str().len()),
            Some(32)
        );
        for bad in [
            &b""[..],
            &[b'a'; 33],
            b"1F0A",
            b"xyz",
            b"12 4",
            b"\xff\xfe",
            b"0x12",
        ] {
            assert!(RemoteId::parse(bad).is_none(), "{bad:?}");
        }
        assert_ne!(RemoteId::parse(b"1f"), RemoteId::parse(b"01f"));
    }
}
