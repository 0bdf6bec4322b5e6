//! Validation of `[link]`: the Zenoh session that joins this site to the
//! other one. Every endpoint is checked here (protocol, address, loopback or
//! TLS), the key expressions are parsed by Zenoh itself, and the Zenoh
//! configuration is built once, so that opening the session can fail only on
//! the network (a port in use, a certificate that does not verify).

use std::net::IpAddr;
use std::path::{Path, PathBuf};

use super::ConfigError;
use super::raw::{RawLink, RawTls};
use super::resolve::Resolver;
use tactile_signal::Side;

/// The protocols compiled in. `quic` is the encrypted one (TLS 1.3 inside
/// QUIC, mutually authenticated). Zenoh's `tls` transport is not built: it
/// reads and writes one rustls connection from two tasks at once through an
/// `UnsafeCell` (eclipse-zenoh/zenoh#2557, open), which corrupted memory
/// here within seconds under load (a gateway died of SIGILL in rustls).
const PROTOCOLS: [&str; 3] = ["tcp", "udp", "quic"];

/// The protocol that encrypts.
const ENCRYPTED: &str = "quic";

/// Reconnection attempts: a quarter second, then doubling up to a second.
const RETRY: &str = "{ period_init_ms: 250, period_max_ms: 1000, period_increase_factor: 2 }";

/// How this site's Zenoh session joins the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkMode {
    /// Both sites are peers: either may listen, either may connect.
    Peer,
    /// This site connects to a Zenoh router (or a listening peer) only.
    Client,
}

/// Certificates of the encrypted link (TLS 1.3 inside QUIC), mutually
/// authenticated: each site presents its own and checks the other's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsConfig {
    /// The certificate authority both sites' certificates chain to.
    pub root_ca: PathBuf,
    /// This site's certificate (presented when listening and when connecting).
    pub certificate: PathBuf,
    /// This site's private key.
    pub private_key: PathBuf,
}

/// The link to the other site, validated.
///
/// The direction whose sender is remote arrives over the link and is
/// predicted here, at its receiving edge; the other direction's samples are
/// relayed onto the link as they arrive from the local peer, unpredicted
/// (the other site predicts them).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkConfig {
    /// The side at the other site.
    pub remote: Side,
    /// Zenoh mode.
    pub mode: LinkMode,
    /// Endpoints this site listens on (`tcp/127.0.0.1:7447`).
    pub listen: Vec<String>,
    /// Endpoints this site connects to.
    pub connect: Vec<String>,
    /// Key expression of the operator's samples.
    pub operator_key: String,
    /// Key expression of the robot's samples.
    pub robot_key: String,
    /// Samples buffered between Zenoh's receiving thread and the forwarding
    /// loop; beyond it arrivals are dropped and counted (a flood).
    pub queue_capacity: usize,
    /// TLS certificates, where an endpoint is `quic/...`.
    pub tls: Option<TlsConfig>,
    /// Zenoh's low-latency transport (`udp/` endpoints only): see
    /// [`LinkConfig::zenoh_config`].
    pub low_latency: bool,
}

impl LinkConfig {
    /// The key expression carrying `side`'s samples.
    pub fn key(&self, side: Side) -> &str {
        match side {
            Side::Operator => &self.operator_key,
            Side::Robot => &self.robot_key,
        }
    }

    /// The liveliness key by which the receiving site says that `side`'s
    /// samples have a consumer there (the local peer subscribes).
    pub fn consumer_key(&self, side: Side) -> String {
        format!("{}/consumer", self.key(side))
    }

    /// The liveliness prefix under which the site relaying `side`'s samples
    /// announces its transport (`<prefix>/<low-latency|standard>/<zid>`).
    pub fn transport_key(&self, side: Side) -> String {
        format!("{}/transport", self.key(side))
    }

    /// The Zenoh session configuration. No multicast scouting: the sites
    /// name each other's endpoints, and nothing else on the network joins.
    ///
    /// With `low_latency`, Zenoh's low-latency unicast transport: a relayed
    /// sample is written to the socket by the thread that relays it (the
    /// forwarding loop) instead of being queued for Zenoh's transmit task,
    /// which saves that task's wake-up on every sample. It has no QoS, so
    /// priority and express do nothing there, and a write the socket cannot
    /// take at once holds the loop until it can. A datagram socket takes it
    /// at once or drops it; a stream (TCP, QUIC) under congestion would hold
    /// the loop until the lease drops the link, so the config check allows
    /// it over `udp/` only. Both sites must set it alike: with it at one site
    /// only, Zenoh falls back to its standard transport without QoS, on which
    /// one direction of the link stopped after about 2 s on a loaded
    /// machine; each site announces its setting, and the other refuses its
    /// samples while they differ (`crate::link`).
    pub fn zenoh_config(&self) -> Result<zenoh::Config, String> {
        let mut c = zenoh::Config::default();
        let json = |v: &[String]| serde_json::to_string(v).unwrap_or_default();
        let mode = match self.mode {
            LinkMode::Peer => "peer",
            LinkMode::Client => "client",
        };
        let mut settings = vec![
            ("mode", format!("\"{mode}\"")),
            ("listen/endpoints", json(&self.listen)),
            ("connect/endpoints", json(&self.connect)),
            ("scouting/multicast/enabled", "false".into()),
            // A restarted site is reconnected within a second; a silent
            // one is dropped after 3 s (the stream timeout acts first).
            ("connect/retry", RETRY.into()),
            ("listen/retry", RETRY.into()),
            ("transport/link/tx/lease", "3000".into()),
        ];
        if let Some(tls) = &self.tls {
            let path =
                |p: &Path| serde_json::to_string(&p.display().to_string()).unwrap_or_default();
            settings.extend([
                ("transport/link/tls/root_ca_certificate", path(&tls.root_ca)),
                (
                    "transport/link/tls/listen_certificate",
                    path(&tls.certificate),
                ),
                (
                    "transport/link/tls/listen_private_key",
                    path(&tls.private_key),
                ),
                (
                    "transport/link/tls/connect_certificate",
                    path(&tls.certificate),
                ),
                (
                    "transport/link/tls/connect_private_key",
                    path(&tls.private_key),
                ),
                ("transport/link/tls/enable_mtls", "true".into()),
            ]);
        }
        if self.low_latency {
            settings.extend([
                ("transport/unicast/lowlatency", "true".into()),
                ("transport/unicast/qos/enabled", "false".into()),
            ]);
        }
        for (key, value) in settings {
            c.insert_json5(key, &value)
                .map_err(|e| format!("zenoh setting {key} = {value}: {e}"))?;
        }
        Ok(c)
    }
}

/// Whether an endpoint's host is this machine only.
fn loopback_host(host: &str) -> bool {
    let bare = host.trim_start_matches('[').trim_end_matches(']');
    bare == "localhost" || bare.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

impl Resolver<'_> {
    pub(super) fn link(&self, raw: &Option<RawLink>) -> Result<Option<LinkConfig>, ConfigError> {
        let Some(l) = raw else { return Ok(None) };
        let remote = match self.required("link.remote", &l.remote)?.as_str() {
            "operator" => Side::Operator,
            "robot" => Side::Robot,
            other => {
                return Err(self.invalid(
                    "link.remote",
                    format!("must be \"operator\" or \"robot\" (the side at the other site), got `{other}`"),
                ));
            }
        };
        let mode = match l.mode.as_str() {
            "peer" => LinkMode::Peer,
            "client" => LinkMode::Client,
            other => {
                return Err(self.invalid(
                    "link.mode",
                    format!("must be \"peer\" or \"client\", got `{other}`"),
                ));
            }
        };
        if l.listen.is_empty() && l.connect.is_empty() {
            return Err(self.invalid(
                "link.connect",
                "neither link.listen nor link.connect names an endpoint: the sites cannot meet",
            ));
        }
        if mode == LinkMode::Client && l.connect.is_empty() {
            return Err(self.invalid("link.connect", "a client must connect to an endpoint"));
        }
        let mut uses_tls = false;
        for (field, list) in [("link.listen", &l.listen), ("link.connect", &l.connect)] {
            for endpoint in list {
                uses_tls |= self.endpoint(field, endpoint, l.allow_insecure)?;
            }
        }
        let tls = match (&l.tls, uses_tls) {
            (Some(t), _) => Some(self.tls(t)?),
            (None, true) => {
                return Err(self.invalid(
                    "link.tls",
                    "a quic/ endpoint needs [link.tls] with root-ca, certificate and private-key",
                ));
            }
            (None, false) => None,
        };
        let operator_key = self.key_expr("link.operator-key", &l.operator_key)?;
        let robot_key = self.key_expr("link.robot-key", &l.robot_key)?;
        if operator_key.intersects(&robot_key) {
            return Err(self.invalid(
                "link.robot-key",
                format!("`{robot_key}` overlaps link.operator-key `{operator_key}`"),
            ));
        }
        if !(16..=65536).contains(&l.queue_capacity) {
            return Err(self.invalid("link.queue-capacity", "must lie in 16..=65536"));
        }
        let stream = l
            .listen
            .iter()
            .chain(&l.connect)
            .find(|e| !e.starts_with("udp/"));
        if let (true, Some(stream)) = (l.low_latency, stream) {
            return Err(self.invalid(
                "link.low-latency",
                format!(
                    "needs udp/ endpoints only, got `{stream}`: it writes each relayed sample \
                     on the forwarding loop, and a congested stream transport would hold \
                     the loop there"
                ),
            ));
        }
        let link = LinkConfig {
            remote,
            mode,
            listen: l.listen.clone(),
            connect: l.connect.clone(),
            operator_key: operator_key.to_string(),
            robot_key: robot_key.to_string(),
            queue_capacity: l.queue_capacity,
            tls,
            low_latency: l.low_latency,
        };
        link.zenoh_config().map_err(|e| self.invalid("link", e))?;
        Ok(Some(link))
    }

    /// Checks one endpoint; returns whether it is encrypted. A non-loopback
    /// endpoint must be encrypted unless `link.allow-insecure` says otherwise.
    fn endpoint(
        &self,
        field: &str,
        endpoint: &str,
        allow_insecure: bool,
    ) -> Result<bool, ConfigError> {
        let bad = |why: String| self.invalid(field, format!("endpoint `{endpoint}`: {why}"));
        let (proto, rest) = endpoint
            .split_once('/')
            .ok_or_else(|| bad("expected <protocol>/<host>:<port>".into()))?;
        if proto == "tls" {
            return Err(bad(
                "Zenoh's tls/ transport is unsound (eclipse-zenoh/zenoh#2557: concurrent reads \
                 and writes of one rustls connection corrupt memory); use quic/, which is \
                 TLS 1.3 too"
                    .into(),
            ));
        }
        if !PROTOCOLS.contains(&proto) {
            return Err(bad(format!(
                "protocol `{proto}` is not built in (one of {})",
                PROTOCOLS.join(", ")
            )));
        }
        // Zenoh's endpoint grammar: `<addr>[?<metadata>][#<config>]`.
        let address = rest.split(['?', '#']).next().unwrap_or_default();
        let (host, port) = address
            .rsplit_once(':')
            .ok_or_else(|| bad("expected <host>:<port>".into()))?;
        if host.is_empty() || port.parse::<u16>().is_err() {
            return Err(bad("expected <host>:<port> with a port in 0..=65535".into()));
        }
        let encrypted = proto == ENCRYPTED;
        if !encrypted && !loopback_host(host) && !allow_insecure {
            return Err(bad(format!(
                "`{host}` is not a loopback address and `{proto}` is unencrypted: use \
                 {ENCRYPTED}/ with [link.tls], or set link.allow-insecure = true"
            )));
        }
        endpoint
            .parse::<zenoh::config::EndPoint>()
            .map_err(|e| bad(e.to_string()))?;
        Ok(encrypted)
    }

    fn tls(&self, t: &RawTls) -> Result<TlsConfig, ConfigError> {
        let file = |field: &str, p: &Option<PathBuf>| -> Result<PathBuf, ConfigError> {
            let path = self.base.join(self.required(field, p)?);
            std::fs::metadata(&path)
                .ok()
                .filter(std::fs::Metadata::is_file)
                .ok_or_else(|| {
                    self.invalid(field, format!("{} is not a readable file", path.display()))
                })?;
            Ok(path)
        };
        Ok(TlsConfig {
            root_ca: file("link.tls.root-ca", &t.root_ca)?,
            certificate: file("link.tls.certificate", &t.certificate)?,
            private_key: file("link.tls.private-key", &t.private_key)?,
        })
    }

    /// A key expression both sites publish on: no wildcards.
    fn key_expr(
        &self,
        field: &str,
        key: &str,
    ) -> Result<zenoh::key_expr::OwnedKeyExpr, ConfigError> {
        let ke = zenoh::key_expr::OwnedKeyExpr::autocanonize(key.to_owned())
            .map_err(|e| self.invalid(field, format!("`{key}` is not a key expression: {e}")))?;
        if ke.is_wild() {
            return Err(self.invalid(
                field,
                format!("`{key}` has a wildcard; samples are published on it"),
            ));
        }
        Ok(ke)
    }
}
