//! Two sites on this machine joined over Zenoh on loopback: at each site a
//! gateway and its peer on iceoryx2 (the robot's site, the operator's site),
//! each direction predicted at its receiving edge. Under the peers' 30 %
//! bursty loss every sequence reaches the other site's peer exactly once,
//! real or predicted, over TCP, UDP (also on Zenoh's low-latency transport)
//! and QUIC, with the operator's clock
//! seconds away from the robot's; and the README's two commands, the
//! shipped site files with their demo peers.

mod harness;

use harness::sites::{free_port, recorded, site_configs, site_stats, spawn_peer};
use harness::stream::{SAMPLES, check_both_ways, impaired_args};
use harness::{Scene, certs};

/// Both sites' gateways and peers (robot's first) under the peers'
/// impairment, the peers' clocks offset by `offsets_ms`, to the end.
fn run_sites(scene: &Scene, configs: [&std::path::Path; 2], offsets_ms: [&str; 2]) {
    let mut robot_gw = scene.gateway_named(configs[0], "gatewayd-robot-site");
    let mut operator_gw = scene.gateway_named(configs[1], "gatewayd-operator-site");
    let mut peers = Vec::new();
    for ((side, seed), (config, offset)) in [("robot", "12"), ("operator", "11")]
        .into_iter()
        .zip(configs.into_iter().zip(offsets_ms))
    {
        let mut args = recorded(scene, side, impaired_args(seed));
        args.push(format!("--clock-offset-ms={offset}"));
        peers.push(spawn_peer(scene, config, side, &args));
    }
    let [robot, operator] = &mut peers[..] else {
        unreachable!("two peers")
    };
    scene.finish(
        &mut [robot, operator],
        &mut [&mut robot_gw, &mut operator_gw],
    );
}

/// `link`: lines added to both sites' `[link]`.
fn two_sites(name: &str, proto: &str, wait: &str, link: &str) {
    let scene = Scene::new(&format!("two-sites-{name}"));
    let endpoint = format!("{proto}/127.0.0.1:{}", free_port(proto));
    let [robot_site, operator_site] = site_configs(&scene, wait, &endpoint, &endpoint, link);
    // The operator's clock is 4 s ahead of the robot's host; the robot's
    // 3 s behind the operator's host. Deadlines come from arrivals alone.
    run_sites(&scene, [&robot_site, &operator_site], ["-3000", "4000"]);
    check_both_ways(&scene.dir);
    // Each site relayed its own side and predicted the other's.
    for (site, relayed_index) in [("robot-site", 1), ("operator-site", 0)] {
        let stats = site_stats(&scene, site);
        let link = stats.gateway.link;
        assert!(link.relayed > 1500, "{site}: relayed {link:?}");
        assert!(link.received > 1500, "{site}: received {link:?}");
        assert_eq!(link.rejected, 0, "{site}: {link:?}");
        assert_eq!(link.relay_errors, 0, "{site}: {link:?}");
        // Every sequence of the other side was published here, real or
        // substituted (the peers' loss and jitter make half of them late,
        // more on a loaded machine).
        let served = &stats.directions[1 - relayed_index].counters;
        assert!(served.forwarded > 0, "{site}: {served:?}");
        assert!(served.substituted > 300, "{site}: {served:?}");
        assert!(
            served.forwarded + served.substituted >= SAMPLES,
            "{site}: {served:?}"
        );
        assert_eq!(served.received, link.received, "{site}: {served:?}");
        // The relayed direction is the other site's: nothing published
        // here, and only the hold built for it (no chain, no refits).
        let relayed = &stats.directions[relayed_index];
        assert_eq!(relayed.counters.forwarded, 0, "{site}: {relayed:?}");
        assert_eq!(relayed.predictor, "zoh", "{site}: {relayed:?}");
        assert_eq!(stats.directions[1 - relayed_index].predictor, "linear");
    }
}

#[test]
fn every_sequence_arrives_exactly_once_across_two_sites_over_tcp() {
    two_sites("tcp", "tcp", "event", "");
}

#[test]
fn every_sequence_arrives_exactly_once_across_two_sites_over_udp_spinning() {
    two_sites("udp", "udp", "spin", "");
}

/// Zenoh's low-latency transport (the relay writes on the forwarding loop).
#[test]
fn every_sequence_arrives_exactly_once_across_two_sites_over_udp_low_latency() {
    two_sites("udp-ll", "udp", "event", "low-latency = true");
}

/// The README's two commands: the shipped site files with their demo
/// peers, over the shipped link (`tcp/127.0.0.1:7447`, so not while those
/// two commands run on this machine), each recording into this test's
/// directory. Each site hears the other, and neither refuses anything.
#[test]
fn the_shipped_site_files_join_over_their_own_link() {
    let scene = Scene::new("shipped-sites");
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut gateways = ["robot-site", "operator-site"].map(|site| {
        let config = scene.dir.join(format!("{site}.toml"));
        let shipped = repo.join(format!("edge-{site}.toml"));
        let text = format!(
            "extends = \"{}\"\n[recording]\ndirectory = \"rec-{site}\"\n",
            shipped.display()
        );
        std::fs::write(&config, text).expect("site config");
        let args = ["--demo", "--demo-duration", "4"];
        scene.gateway_named_with(&config, &format!("gatewayd-{site}"), &args)
    });
    for gw in &mut gateways {
        gw.wait_success(&scene);
    }
    for (site, remote) in [("robot-site", 0), ("operator-site", 1)] {
        let stats = site_stats(&scene, site);
        let link = stats.gateway.link;
        assert!(link.received > 1000, "{site}: {link:?}");
        assert!(link.relayed > 1000, "{site}: {link:?}");
        assert_eq!(
            link.rejected + link.mismatched + link.dropped,
            0,
            "{site}: {link:?}"
        );
        let served = &stats.directions[remote].counters;
        assert!(served.forwarded > 500, "{site}: {served:?}");
    }
}

/// Mutual TLS (QUIC) on loopback with certificates made here: the same
/// exactly-once streams.
#[test]
fn every_sequence_arrives_exactly_once_across_two_sites_over_quic_with_mutual_tls() {
    let scene = Scene::new("two-sites-tls");
    certs::certificates(&scene.dir);
    let endpoint = format!("quic/localhost:{}", free_port("udp"));
    // `site_configs` writes both sites; each then names its own certificate.
    let [robot_site, operator_site] = tls_sites(&scene, &endpoint, ["", ""]);
    run_sites(&scene, [&robot_site, &operator_site], ["0", "0"]);
    check_both_ways(&scene.dir);
}

/// Both sites' configs on `endpoint`, each naming its own certificate
/// under the scene's directory joined with `dirs` (robot, operator).
fn tls_sites(scene: &Scene, endpoint: &str, dirs: [&str; 2]) -> [std::path::PathBuf; 2] {
    let sites = site_configs(scene, "event", endpoint, endpoint, "");
    for ((path, site), dir) in sites.iter().zip(["robot-site", "operator-site"]).zip(dirs) {
        let mut text = std::fs::read_to_string(path).expect("read");
        let at = |f: &str| format!("{dir}{}{f}", if dir.is_empty() { "" } else { "/" });
        text.push_str(&format!(
            "\n[link.tls]\nroot-ca = \"{}\"\ncertificate = \"{}\"\nprivate-key = \"{}\"\n",
            at("ca.pem"),
            at(&format!("{site}.pem")),
            at(&format!("{site}.key")),
        ));
        std::fs::write(path, text).expect("write");
    }
    sites
}

/// An operator's site whose certificates another CA signed never joins:
/// nothing of its stream reaches the robot, which gets no real operator
/// sample at all.
#[test]
fn a_site_certified_by_another_ca_is_never_let_in() {
    let scene = Scene::new("two-sites-tls-rogue");
    certs::certificates(&scene.dir);
    certs::certificates(&scene.dir.join("rogue"));
    let endpoint = format!("quic/localhost:{}", free_port("udp"));
    let [robot_site, operator_site] = tls_sites(&scene, &endpoint, ["", "rogue"]);
    let mut robot_gw = scene.gateway_named(&robot_site, "gatewayd-robot-site");
    let mut operator_gw = scene.gateway_named(&operator_site, "gatewayd-operator-site");
    let args = |side| recorded(&scene, side, vec!["--samples".into(), "3000".into()]);
    let mut robot = spawn_peer(&scene, &robot_site, "robot", &args("robot"));
    let mut operator = spawn_peer(&scene, &operator_site, "operator", &args("operator"));
    scene.finish(
        &mut [&mut robot, &mut operator],
        &mut [&mut robot_gw, &mut operator_gw],
    );
    let link = site_stats(&scene, "robot-site").gateway.link;
    assert_eq!((link.received, link.rejected), (0, 0), "{link:?}");
    let rows = harness::read_rows(&scene.dir.join("robot_rx.npy"));
    assert!(
        rows.is_empty(),
        "{} operator samples reached the robot",
        rows.len()
    );
}
