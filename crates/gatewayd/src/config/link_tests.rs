//! `[link]` and `extends`: every refusal names its key.

use std::path::Path;

use super::tests::{MINIMAL, field_of, parse};
use super::{ConfigError, LinkMode};
use tactile_predictor::PredictorSpec;
use tactile_signal::Side;

fn with_link(link: &str) -> String {
    format!("{MINIMAL}\n[link]\n{link}\n")
}

#[test]
fn no_link_section_means_both_peers_on_this_host() {
    let c = parse(MINIMAL).expect("valid");
    assert!(c.link.is_none());
    assert!(!c.arrives_over_link(Side::Operator) && !c.relayed_over_link(Side::Robot));
}

#[test]
fn a_link_defaults_to_a_peer_listening_on_loopback() {
    let c = parse(&with_link(r#"remote = "operator""#)).expect("valid");
    let l = c.link.as_ref().expect("link");
    assert_eq!(l.mode, LinkMode::Peer);
    assert_eq!(l.listen, ["tcp/127.0.0.1:7447"]);
    assert!(l.connect.is_empty() && l.tls.is_none());
    assert_eq!(l.key(Side::Operator), "tactile/operator");
    assert!(c.arrives_over_link(Side::Operator) && c.relayed_over_link(Side::Robot));
    assert!(!c.arrives_over_link(Side::Robot) && !c.relayed_over_link(Side::Operator));
    assert!(c.summary().contains("operator at the other site"));
}

#[test]
fn each_bad_link_field_is_refused_by_name() {
    let cases: &[(&str, &str)] = &[
        ("", "link.remote"),
        (r#"remote = "both""#, "link.remote"),
        ("remote = \"robot\"\nmode = \"router\"", "link.mode"),
        ("remote = \"robot\"\nlisten = []", "link.connect"),
        ("remote = \"robot\"\nmode = \"client\"", "link.connect"),
        (
            "remote = \"robot\"\nlisten = [\"tls/127.0.0.1:7447\"]",
            "link.listen",
        ),
        (
            "remote = \"robot\"\nlisten = [\"tcp/127.0.0.1\"]",
            "link.listen",
        ),
        (
            "remote = \"robot\"\nlisten = [\"tcp/127.0.0.1:99999\"]",
            "link.listen",
        ),
        (
            "remote = \"robot\"\nlisten = [\"127.0.0.1:7447\"]",
            "link.listen",
        ),
        // Not loopback and not encrypted.
        (
            "remote = \"robot\"\nlisten = [\"tcp/0.0.0.0:7447\"]",
            "link.listen",
        ),
        (
            "remote = \"robot\"\nconnect = [\"udp/10.0.0.2:7447\"]",
            "link.connect",
        ),
        (
            "remote = \"robot\"\nconnect = [\"tcp/robot.example:7447\"]",
            "link.connect",
        ),
        // Encryption without certificates.
        (
            "remote = \"robot\"\nconnect = [\"quic/10.0.0.2:7447\"]",
            "link.tls",
        ),
        (
            "remote = \"robot\"\nrobot-key = \"tactile/*\"",
            "link.robot-key",
        ),
        (
            "remote = \"robot\"\noperator-key = \"a//b\"",
            "link.operator-key",
        ),
        (
            "remote = \"robot\"\nrobot-key = \"tactile/operator\"",
            "link.robot-key",
        ),
        (
            "remote = \"robot\"\nqueue-capacity = 0",
            "link.queue-capacity",
        ),
        (
            "remote = \"robot\"\nqueue-capacity = 1000000",
            "link.queue-capacity",
        ),
        (
            "remote = \"robot\"\n[link.tls]\nroot-ca = \"/no/such/ca.pem\"\ncertificate = \"/no/c\"\nprivate-key = \"/no/k\"",
            "link.tls.root-ca",
        ),
        ("remote = \"robot\"\n[link.tls]", "link.tls.root-ca"),
        // The low-latency transport writes on the forwarding loop: datagrams only.
        ("remote = \"robot\"\nlow-latency = true", "link.low-latency"),
        (
            "remote = \"robot\"\nlow-latency = true\nlisten = [\"udp/127.0.0.1:7447\"]\nconnect = [\"tcp/127.0.0.1:7448\"]",
            "link.low-latency",
        ),
    ];
    for (link, field) in cases {
        assert_eq!(field_of(&with_link(link)), *field, "{link}");
    }
}

#[test]
fn the_low_latency_transport_is_asked_of_zenoh_over_udp() {
    let asked = |link: &str| {
        let c = parse(&with_link(link)).expect("valid");
        let z = c.link.expect("link").zenoh_config().expect("zenoh config");
        let get = |key| z.get_json(key).expect(key);
        (
            get("transport/unicast/lowlatency"),
            get("transport/unicast/qos/enabled"),
        )
    };
    assert_eq!(
        asked("remote = \"robot\"\nlow-latency = true\nlisten = [\"udp/127.0.0.1:7447\"]"),
        ("true".to_owned(), "false".to_owned())
    );
    assert_eq!(
        asked("remote = \"robot\""),
        ("false".to_owned(), "true".to_owned())
    );
}

#[test]
fn a_remote_endpoint_without_tls_needs_allow_insecure_said_explicitly() {
    let link = "remote = \"robot\"\nlisten = []\nconnect = [\"tcp/10.0.0.2:7447\"]";
    assert_eq!(field_of(&with_link(link)), "link.connect");
    let c = parse(&with_link(&format!("{link}\nallow-insecure = true"))).expect("valid");
    assert_eq!(c.link.expect("link").connect, ["tcp/10.0.0.2:7447"]);
    for host in ["localhost", "[::1]", "127.0.0.2"] {
        let l = format!("remote = \"robot\"\nlisten = [\"udp/{host}:7447\"]");
        parse(&with_link(&l)).unwrap_or_else(|e| panic!("{host}: {e}"));
    }
}

#[test]
fn tls_certificates_resolve_against_the_config_file() {
    let dir = tempdir();
    for f in ["ca.pem", "site.pem", "site.key"] {
        std::fs::write(dir.join(f), "x").expect("write");
    }
    let text = with_link(
        "remote = \"operator\"\nlisten = [\"quic/0.0.0.0:7447\"]\n[link.tls]\nroot-ca = \"ca.pem\"\ncertificate = \"site.pem\"\nprivate-key = \"site.key\"",
    );
    let c = Config::parse(&text, &dir.join("edge.toml")).expect("valid");
    let tls = c.link.expect("link").tls.expect("tls");
    assert_eq!(tls.root_ca, dir.join("ca.pem"));
    assert_eq!(tls.private_key, dir.join("site.key"));
}

use super::Config;

fn tempdir() -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "tactile-link-config-{}-{}",
        std::process::id(),
        std::thread::current()
            .name()
            .unwrap_or("t")
            .replace("::", "-")
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("tempdir");
    dir
}

#[test]
fn extends_merges_tables_key_by_key_and_replaces_arrays() {
    let dir = tempdir();
    std::fs::write(dir.join("base.toml"), MINIMAL).expect("base");
    let site = r#"extends = "base.toml"
[gateway]
node-name = "site-gw"
[operator.predictor]
kind = "chain"
members = [{ kind = "zoh" }]
[link]
remote = "robot"
"#;
    std::fs::write(dir.join("site.toml"), site).expect("site");
    let c = Config::load(&dir.join("site.toml")).expect("valid");
    assert_eq!(c.node_name, "site-gw");
    // Kept from the base.
    assert_eq!(c.operator.params.stream.period_ns, 1_000_000);
    assert_eq!(c.services.robot_in, "t/robot/in");
    // The members array is the site's, whole: one member, the hold.
    match &c.operator.predictor {
        PredictorSpec::Chain { members, .. } => {
            assert!(
                matches!(members[..], [PredictorSpec::Zoh { .. }]),
                "{members:?}"
            );
        }
        other => panic!("a chain expected, got {other:?}"),
    }
    assert_eq!(c.link.expect("link").remote, Side::Robot);
}

#[test]
fn extends_refuses_cycles_missing_bases_and_unknown_keys() {
    let dir = tempdir();
    std::fs::write(dir.join("a.toml"), "extends = \"b.toml\"\n").expect("a");
    std::fs::write(dir.join("b.toml"), "extends = \"a.toml\"\n").expect("b");
    assert!(matches!(
        Config::load(&dir.join("a.toml")),
        Err(ConfigError::Invalid { field, .. }) if field == "extends"
    ));
    std::fs::write(dir.join("c.toml"), "extends = \"missing.toml\"\n").expect("c");
    assert!(matches!(
        Config::load(&dir.join("c.toml")),
        Err(ConfigError::Read { path, .. }) if path.ends_with("missing.toml")
    ));
    std::fs::write(dir.join("d.toml"), "extends = 3\n").expect("d");
    assert!(matches!(
        Config::load(&dir.join("d.toml")),
        Err(ConfigError::Invalid { field, .. }) if field == "extends"
    ));
    std::fs::write(dir.join("base.toml"), MINIMAL).expect("base");
    std::fs::write(
        dir.join("e.toml"),
        "extends = \"base.toml\"\n[gateway]\nno-such-key = 1\n",
    )
    .expect("e");
    match Config::load(&dir.join("e.toml")) {
        Err(ConfigError::Parse { message, .. }) => {
            assert!(message.contains("no-such-key"), "{message}")
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn the_shipped_site_configs_are_valid_and_mirror_each_other() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let robot = Config::load(&root.join("edge-robot-site.toml")).expect("robot site");
    let operator = Config::load(&root.join("edge-operator-site.toml")).expect("operator site");
    let (r, o) = (robot.link.expect("link"), operator.link.expect("link"));
    assert_eq!((r.remote, o.remote), (Side::Operator, Side::Robot));
    assert_eq!(r.listen, o.connect);
    assert_eq!(
        (r.key(Side::Robot), r.key(Side::Operator)),
        (o.key(Side::Robot), o.key(Side::Operator))
    );
    assert_ne!(robot.services.operator_out, operator.services.operator_out);
    assert_ne!(robot.node_name, operator.node_name);
}
