//! Two sites on this machine: their configs and recordings.

use std::path::PathBuf;

use super::{Proc, Scene, last_stats, read_mcap};

/// A loopback port nothing listens on now (TCP or UDP).
pub fn free_port(proto: &str) -> u16 {
    if proto == "udp" {
        let s = std::net::UdpSocket::bind("127.0.0.1:0").expect("udp bind");
        s.local_addr().expect("addr").port()
    } else {
        let s = std::net::TcpListener::bind("127.0.0.1:0").expect("tcp bind");
        s.local_addr().expect("addr").port()
    }
}

/// The two sites' configs, each extending the scene's `edge.toml`: their
/// own node and service names (one machine, one iceoryx2 namespace), the
/// robot's site listening on `listen`, the operator's connecting to
/// `connect` (the same endpoint, or a proxy in front of it); `link` is
/// appended to both `[link]` sections.
pub fn site_configs(
    scene: &Scene,
    wait: &str,
    listen: &str,
    connect: &str,
    link: &str,
) -> [PathBuf; 2] {
    // Four processes per scene, several scenes at once on a small machine:
    // a stall of the scheduler must not read as a lost stream.
    scene.config(wait, &[("stream-timeout-ms", "2000")]);
    let n = &scene.name;
    let site = |site: &str, remote: &str, ends: &str| {
        let text = format!(
            r#"extends = "edge.toml"

[gateway]
node-name = "{n}-{site}-gw"

[services]
operator-in = "{n}/{site}/operator/in"
operator-out = "{n}/{site}/operator/out"
robot-in = "{n}/{site}/robot/in"
robot-out = "{n}/{site}/robot/out"
stats = "{n}/{site}/stats"

[recording]
directory = "rec-{site}"

[link]
remote = "{remote}"
operator-key = "{n}/operator"
robot-key = "{n}/robot"
{ends}
{link}
"#
        );
        let path = scene.dir.join(format!("{site}.toml"));
        std::fs::write(&path, text).expect("site config");
        path
    };
    [
        site(
            "robot-site",
            "operator",
            &format!("listen = [\"{listen}\"]\nconnect = []"),
        ),
        site(
            "operator-site",
            "robot",
            &format!("listen = []\nconnect = [\"{connect}\"]"),
        ),
    ]
}

/// The last `/stats` of a site's recording.
pub fn site_stats(scene: &Scene, site: &str) -> tactile_gatewayd::StatsSnapshot {
    let dir = scene.dir.join(format!("rec-{site}"));
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    files.sort();
    let last = files.last().expect("a recording");
    last_stats(&read_mcap(last, false))
}

/// `args` plus the records of what the `side` peer received and sent
/// (`<side>_rx.npy`, `<side>_tx.npy` in the scene's directory).
pub fn recorded(scene: &Scene, side: &str, mut args: Vec<String>) -> Vec<String> {
    let d = scene.dir.display();
    args.push(format!("--record={d}/{side}_rx.npy"));
    args.push(format!("--record-sent={d}/{side}_tx.npy"));
    args
}

pub fn spawn_peer(scene: &Scene, config: &std::path::Path, side: &str, args: &[String]) -> Proc {
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    scene.peer(config, side, &refs)
}
