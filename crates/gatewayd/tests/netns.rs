//! The two sites in two network namespaces joined by a veth pair, so that
//! the link crosses a real network device (its own addresses, its own
//! routes) rather than loopback. Needs root and `ip netns`: where creating
//! a namespace is refused it is skipped with a message, CI included (a
//! container without CAP_SYS_ADMIN); where it works, it must pass.

mod harness;

use std::process::Command;

use harness::sites::{free_port, recorded, site_configs, site_stats};
use harness::stream::{check_both_ways, impaired_args};
use harness::{GATEWAYD, PEER, Scene};

/// Two namespaces and the veth pair between them, removed on drop.
struct Namespaces {
    names: [String; 2],
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

impl Namespaces {
    /// `10.77.x.1` in the first, `10.77.x.2` in the second.
    fn new(tag: u32) -> Result<Namespaces, String> {
        let names = [format!("tactile-{tag}-a"), format!("tactile-{tag}-b")];
        let ns = Namespaces { names };
        let [a, b] = &ns.names;
        // veth names are at most 15 bytes.
        let (va, vb) = (
            format!("tv{}a", tag % 100_000),
            format!("tv{}b", tag % 100_000),
        );
        let net = tag % 250 + 1;
        ip(&["netns", "add", a])?;
        ip(&["netns", "add", b])?;
        ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb])?;
        ip(&["link", "set", &va, "netns", a])?;
        ip(&["link", "set", &vb, "netns", b])?;
        for (n, dev, host) in [(a, &va, 1), (b, &vb, 2)] {
            ip(&[
                "-n",
                n,
                "addr",
                "add",
                &format!("10.77.{net}.{host}/24"),
                "dev",
                dev,
            ])?;
            ip(&["-n", n, "link", "set", dev, "up"])?;
            ip(&["-n", n, "link", "set", "lo", "up"])?;
        }
        Ok(ns)
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        for n in &self.names {
            let _ = ip(&["netns", "del", n]);
        }
    }
}

#[test]
fn every_sequence_arrives_exactly_once_across_a_veth_pair_between_namespaces() {
    // SAFETY: geteuid(2) has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipping: network namespaces need root");
        return;
    }
    let tag = std::process::id();
    let ns = match Namespaces::new(tag) {
        Ok(ns) => ns,
        Err(e) => {
            eprintln!("skipping: this machine refuses network namespaces: {e}");
            return;
        }
    };
    let net = tag % 250 + 1;
    let scene = Scene::new("netns");
    // Not loopback, so unencrypted TCP must be asked for by name.
    let listen = format!("tcp/10.77.{net}.1:{}", free_port("tcp"));
    let [robot_site, operator_site] =
        site_configs(&scene, "event", &listen, &listen, "allow-insecure = true");
    let [robot_ns, operator_ns] = &ns.names;
    let arg = |p: &std::path::Path| p.display().to_string();
    let (robot_cfg, operator_cfg) = (arg(&robot_site), arg(&operator_site));
    let mut gateways = [
        scene.in_netns(
            robot_ns,
            "gatewayd-robot-site",
            GATEWAYD,
            &["--config", &robot_cfg],
        ),
        scene.in_netns(
            operator_ns,
            "gatewayd-operator-site",
            GATEWAYD,
            &["--config", &operator_cfg],
        ),
    ];
    let mut peers = Vec::new();
    for (namespace, config, side, seed) in [
        (robot_ns, &robot_cfg, "robot", "12"),
        (operator_ns, &operator_cfg, "operator", "11"),
    ] {
        let mut args = vec![
            "--config".to_owned(),
            config.clone(),
            "--side".into(),
            side.into(),
            "--node-name".into(),
            format!("{}-{side}", scene.name),
        ];
        args.extend(recorded(&scene, side, impaired_args(seed)));
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        peers.push(scene.in_netns(namespace, side, PEER, &refs));
    }
    let [g0, g1] = &mut gateways;
    let mut peer_refs: Vec<&mut harness::Proc> = peers.iter_mut().collect();
    scene.finish(&mut peer_refs, &mut [g0, g1]);
    check_both_ways(&scene.dir);
    for site in ["robot-site", "operator-site"] {
        let link = site_stats(&scene, site).gateway.link;
        assert!(
            link.received > 1500 && link.relayed > 1500,
            "{site}: {link:?}"
        );
    }
    drop(ns);
}
