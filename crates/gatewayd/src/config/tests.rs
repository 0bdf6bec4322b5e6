use std::path::Path;

use tactile_predictor::PredictorSpec;

use super::*;

/// The smallest valid configuration: every required key, nothing else.
pub(super) const MINIMAL: &str = r#"
[gateway]
sample-period-us = 1000
deadline-slack-us = 1500

[services]
operator-in = "t/operator/in"
operator-out = "t/operator/out"
robot-in = "t/robot/in"
robot-out = "t/robot/out"
stats = "t/stats"

[operator.predictor]
kind = "chain"
members = [{ kind = "onnx", bundle = "no/such/bundle", optional = true }, { kind = "gp" }, { kind = "zoh" }]

[operator.safety]
max-predictions = 50
recover-samples = 20
variance-limit = 10.0
force-ramp-ms = 200
release-ramp-ms = 20
position-limit = 3.0
velocity-limit = 20.0
force-limit = 20.0
position-step = 0.05
velocity-step = 2.5
force-step = 4.0

[robot.predictor]
kind = "zoh"

[robot.safety]
max-predictions = 50
recover-samples = 20
variance-limit = 10.0
force-ramp-ms = 200
release-ramp-ms = 20
position-limit = 3.0
velocity-limit = 20.0
force-limit = 20.0
position-step = 0.05
velocity-step = 2.5
force-step = 4.0
"#;

pub(super) fn parse(text: &str) -> Result<Config, ConfigError> {
    Config::parse(text, Path::new("/etc/tactile/edge.toml"))
}

/// The field an invalid configuration names.
pub(super) fn field_of(text: &str) -> String {
    match parse(text) {
        Err(ConfigError::Invalid { field, .. }) => field,
        Err(other) => panic!("expected an invalid field, got {other}"),
        Ok(_) => panic!("expected an invalid field, the config was accepted"),
    }
}

fn with(key: &str, value: &str) -> String {
    let prefix = format!("{key} = ");
    assert!(
        MINIMAL.lines().any(|l| l.starts_with(&prefix)),
        "{key} is not in the minimal config"
    );
    MINIMAL
        .lines()
        .map(|l| {
            if l.starts_with(&prefix) {
                format!("{key} = {value}")
            } else {
                l.to_owned()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn adding(section: &str, line: &str) -> String {
    let header = format!("[{section}]");
    if MINIMAL.contains(&header) {
        MINIMAL.replacen(&header, &format!("{header}\n{line}"), 1)
    } else {
        format!("{MINIMAL}\n{header}\n{line}\n")
    }
}

#[test]
fn the_minimal_config_takes_every_other_value_from_the_section_defaults() {
    let c = parse(MINIMAL).expect("valid");
    let s = &c.operator.params.stream;
    assert_eq!(c.node_name, "tactile-gatewayd");
    assert_eq!(c.wait, WaitStrategy::Event);
    assert_eq!(c.deadline_lead_ns, 100_000);
    assert_eq!((s.period_ns, s.slack_ns), (1_000_000, 1_500_000));
    assert_eq!(s.stream_timeout_ns, 500_000_000);
    assert_eq!((s.reorder_capacity, s.score_window), (64, 4096));
    assert_eq!((s.resync_gap, s.anchor_window), (1000, 1000));
    assert!(!s.forward_late && !s.predict_ahead);
    assert_eq!(c.robot.params.stream, *s);
    assert_eq!(c.services.subscriber_buffer, 1024);
    assert_eq!(c.recording, None);
    assert_eq!(c.metrics.stats_interval, Duration::from_secs(1));
    assert_eq!(c.metrics.log_interval, Duration::from_secs(5));
    assert_eq!(c.demo.trace, "sim");
    assert_eq!(c.demo.duration, Duration::from_secs(20));
    assert_eq!(c.operator.params.schema.len(), 9);
}

#[test]
fn every_key_without_a_default_is_named_when_missing() {
    for key in [
        "gateway.sample-period-us",
        "gateway.deadline-slack-us",
        "services.operator-in",
        "services.operator-out",
        "services.robot-in",
        "services.robot-out",
        "services.stats",
        "operator.safety.max-predictions",
        "operator.safety.variance-limit",
        "operator.safety.force-ramp-ms",
        "operator.safety.force-limit",
        "operator.safety.recover-samples",
        "operator.safety.release-ramp-ms",
        "operator.safety.position-limit",
        "operator.safety.velocity-limit",
        "operator.safety.position-step",
        "operator.safety.velocity-step",
        "operator.safety.force-step",
    ] {
        let name = key.rsplit('.').next().expect("key");
        let text: String = MINIMAL
            .lines()
            .filter(|l| !l.starts_with(&format!("{name} = ")))
            .collect::<Vec<_>>()
            .join("\n");
        // The robot's copies of the safety keys go too: the operator's are named first.
        assert_eq!(field_of(&text), key);
    }
    let text = MINIMAL.replace("[robot.predictor]\nkind = \"zoh\"\n", "");
    assert_eq!(field_of(&text), "robot.predictor");
}

#[test]
fn gateway_timing_rules_name_their_key() {
    let cases = [
        (with("sample-period-us", "0"), "gateway.sample-period-us"),
        (with("deadline-slack-us", "-1"), "gateway.deadline-slack-us"),
        (
            adding("gateway", "stream-timeout-ms = 2"),
            "gateway.stream-timeout-ms",
        ),
        (
            adding("gateway", "deadline-lead-us = 5000"),
            "gateway.deadline-lead-us",
        ),
        (
            adding("gateway", "reorder-capacity = 0"),
            "gateway.reorder-capacity",
        ),
        (
            adding("gateway", "reorder-capacity = 5000"),
            "gateway.reorder-capacity",
        ),
        (
            adding("gateway", "score-window = 8"),
            "gateway.score-window",
        ),
        (
            adding("gateway", "reorder-capacity = 128\nresync-gap = 100"),
            "gateway.resync-gap",
        ),
        (
            adding("gateway", "anchor-window = 0"),
            "gateway.anchor-window",
        ),
        (
            adding("gateway", &format!("node-name = \"{}\"", "n".repeat(4096))),
            "gateway.node-name",
        ),
    ];
    for (text, field) in cases {
        assert_eq!(field_of(&text), field);
    }
}

#[test]
fn service_rules_name_their_key() {
    assert_eq!(
        field_of(&with("robot-in", "\"t/operator/in\"")),
        "services.robot-in"
    );
    assert_eq!(field_of(&with("stats", "\"\"")), "services.stats");
    assert_eq!(
        field_of(&adding("services", "subscriber-buffer = 4")),
        "services.subscriber-buffer"
    );
    for bad in ["0", "9"] {
        assert_eq!(
            field_of(&adding("services", &format!("input-publishers = {bad}"))),
            "services.input-publishers"
        );
    }
}

#[test]
fn direction_rules_name_their_key() {
    let cases = [
        (
            with("max-predictions", "0"),
            "operator.safety.max-predictions",
        ),
        (
            with("variance-limit", "0"),
            "operator.safety.variance-limit",
        ),
        (with("force-ramp-ms", "-5"), "operator.safety.force-ramp-ms"),
        (with("force-limit", "nan"), "operator.safety.force-limit"),
        (
            adding("operator", "schema = \"seven-dof\""),
            "operator.schema",
        ),
        (
            adding("operator.accuracy-range", "q_x = 1.0"),
            "operator.accuracy-range.q_x",
        ),
        (
            adding("robot.accuracy-range", "f_x = 0.0"),
            "robot.accuracy-range.f_x",
        ),
    ];
    for (text, field) in cases {
        assert_eq!(field_of(&text), field);
    }
}

#[test]
fn the_envelope_takes_each_kind_s_limit_and_step_and_per_channel_overrides() {
    let text = adding(
        "operator.safety.envelope.p_z",
        "min = -0.5\nmax = 2.5\nmax-step = 0.01",
    );
    let c = parse(&with("force-limit", "0.5")).expect("valid");
    let c2 = parse(&text).expect("valid");
    let p = &c.operator.params;
    for (channel, e) in p.schema.channels.iter().zip(&p.safety.envelope) {
        let (limit, step) = match channel.kind {
            tactile_signal::ChannelKind::Position => (3.0, 0.05),
            tactile_signal::ChannelKind::Velocity => (20.0, 2.5),
            tactile_signal::ChannelKind::Force => (0.5, 4.0),
        };
        assert_eq!((e.min, e.max, e.max_step), (-limit, limit, step));
    }
    let z = c2.operator.params.schema.index_of("p_z").expect("p_z");
    let e = c2.operator.params.safety.envelope[z];
    assert_eq!((e.min, e.max, e.max_step), (-0.5, 2.5, 0.01));
    assert_eq!(c2.robot.params.safety.envelope[z].max, 3.0);
}

#[test]
fn envelope_and_budget_rules_name_their_key() {
    let cases = [
        (
            with("recover-samples", "0"),
            "operator.safety.recover-samples",
        ),
        (
            with("max-predictions", "4294967295"),
            "operator.safety.max-predictions",
        ),
        (
            with("release-ramp-ms", "0"),
            "operator.safety.release-ramp-ms",
        ),
        (with("position-step", "-1"), "operator.safety.position-step"),
        (
            with("velocity-limit", "inf"),
            "operator.safety.velocity-limit",
        ),
        (
            adding("operator.safety.envelope.q_x", "min = 0.0"),
            "operator.safety.envelope.q_x",
        ),
        (
            adding("operator.safety.envelope.p_x", "min = 1.0\nmax = 0.5"),
            "operator.safety.envelope.p_x.max",
        ),
        (
            adding("operator.safety.envelope.p_x", "max = 11.0"),
            "operator.safety.envelope.p_x.max",
        ),
        (
            adding("operator.safety.envelope.f_x", "max-step = nan"),
            "operator.safety.envelope.f_x.max-step",
        ),
    ];
    for (text, field) in cases {
        assert_eq!(field_of(&text), field);
    }
}

#[test]
fn timings_under_which_the_stream_is_lost_before_the_safe_state_are_refused() {
    // slack 1.5 ms + 51 periods + a 200 ms ramp = 252.5 ms.
    let refused = adding("gateway", "stream-timeout-ms = 250");
    assert_eq!(field_of(&refused), "operator.safety.max-predictions");
    assert!(parse(&adding("gateway", "stream-timeout-ms = 253")).is_ok());
    // A force step too small to follow the ramp lengthens the way down:
    // 20 N at 0.02 N per period is 1 s.
    let slow = with("force-step", "0.02");
    assert_eq!(field_of(&slow), "operator.safety.max-predictions");
}

#[test]
fn numeric_fields_that_round_to_nothing_or_overflow_are_refused() {
    let cases = [
        (
            with("sample-period-us", "0.0001"),
            "gateway.sample-period-us",
        ),
        (
            with("sample-period-us", "1e300"),
            "gateway.sample-period-us",
        ),
        (
            with("deadline-slack-us", "1e300"),
            "gateway.deadline-slack-us",
        ),
        (
            adding("gateway", "stream-timeout-ms = 1e300"),
            "gateway.stream-timeout-ms",
        ),
        (
            adding("gateway", "resync-gap = 18446744073709551615"),
            "gateway.resync-gap",
        ),
        (
            adding("gateway", "anchor-window = 18446744073709551615"),
            "gateway.anchor-window",
        ),
        (
            with("force-ramp-ms", "1e300"),
            "operator.safety.force-ramp-ms",
        ),
        (
            with("force-ramp-ms", "1e-9"),
            "operator.safety.force-ramp-ms",
        ),
        (
            adding("metrics", "stats-interval-ms = 1e300"),
            "metrics.stats-interval-ms",
        ),
        (
            adding("metrics", "log-interval-s = 1e-12"),
            "metrics.log-interval-s",
        ),
        (adding("demo", "duration-s = 1e300"), "demo.duration-s"),
        (
            adding("recording", "enabled = true\nrotate-interval-s = 1e300"),
            "recording.rotate-interval-s",
        ),
        (
            adding("recording", "enabled = true\nrotate-size-mb = 1e300"),
            "recording.rotate-size-mb",
        ),
        (
            adding("recording", "enabled = true\nflush-interval-ms = 1e-9"),
            "recording.flush-interval-ms",
        ),
    ];
    for (text, field) in cases {
        assert_eq!(field_of(&text), field, "{text}");
    }
}

#[test]
fn predictor_rules_name_the_key_inside_the_spec() {
    let required = MINIMAL.replace(", optional = true", "");
    assert_eq!(field_of(&required), "operator.predictor.members[0].bundle");
    let channel = MINIMAL.replace(
        "{ kind = \"gp\" }",
        "{ kind = \"gp\", input-channels = [\"q_x\"] }",
    );
    assert_eq!(
        field_of(&channel),
        "operator.predictor.members[1].input-channels[0]"
    );
    let gate = MINIMAL.replace(
        "kind = \"chain\"",
        "kind = \"chain\"\nvariance-bound = -1.0",
    );
    assert_eq!(field_of(&gate), "operator.predictor.variance-bound");
    let empty = MINIMAL.replace(
        "members = [{ kind = \"onnx\", bundle = \"no/such/bundle\", optional = true }, { kind = \"gp\" }, { kind = \"zoh\" }]",
        "members = [{ kind = \"onnx\", bundle = \"no/such/bundle\", optional = true }]",
    );
    assert_eq!(field_of(&empty), "operator.predictor.members");
    match parse(&MINIMAL.replace("kind = \"zoh\"\n", "kind = \"kalman\"\n")) {
        Err(ConfigError::Parse { message, .. }) => assert!(message.contains("kalman"), "{message}"),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn bundle_paths_resolve_against_the_config_directory_and_absent_optional_ones_are_reported() {
    let c = parse(MINIMAL).expect("valid");
    let PredictorSpec::Chain { members, .. } = &c.operator.predictor else {
        panic!("a chain");
    };
    let PredictorSpec::Onnx { bundle, .. } = &members[0] else {
        panic!("an onnx member");
    };
    assert_eq!(bundle, Path::new("/etc/tactile/no/such/bundle"));
    assert_eq!(c.operator.predictor.absent_bundles(), [bundle.as_path()]);
}

#[test]
fn recording_and_metrics_rules_name_their_key() {
    let cases = [
        (
            "recording",
            "enabled = true\nflush-interval-ms = 5000",
            "recording.flush-interval-ms",
        ),
        (
            "recording",
            "enabled = true\nqueue-capacity = 10",
            "recording.queue-capacity",
        ),
        (
            "recording",
            "enabled = true\nrotate-size-mb = 0",
            "recording.rotate-size-mb",
        ),
        (
            "recording",
            "enabled = true\nrotate-interval-s = -1",
            "recording.rotate-interval-s",
        ),
        (
            "metrics",
            "prometheus-listen = \"0.0.0.0:9464\"",
            "metrics.prometheus-listen",
        ),
        (
            "metrics",
            "prometheus-listen = \"localhost\"",
            "metrics.prometheus-listen",
        ),
        (
            "metrics",
            "stats-interval-ms = 0",
            "metrics.stats-interval-ms",
        ),
        ("metrics", "log-interval-s = inf", "metrics.log-interval-s"),
        (
            "recording",
            "enabled = true\nmode = \"666\"",
            "recording.mode",
        ),
        (
            "recording",
            "enabled = true\nmode = \"400\"",
            "recording.mode",
        ),
        (
            "recording",
            "enabled = true\nmode = \"9\"",
            "recording.mode",
        ),
    ];
    for (section, line, field) in cases {
        assert_eq!(field_of(&adding(section, line)), field);
    }
    let c = parse(&adding("recording", "enabled = true")).expect("valid");
    let r = c.recording.expect("enabled");
    assert_eq!(r.directory, Path::new("/etc/tactile/recordings"));
    assert_eq!(r.rotate_size_bytes, 256_000_000);
    assert_eq!(r.mode, 0o600);
    assert_eq!(r.on_failure, RecorderPolicy::KeepForwarding);
}

#[test]
fn demo_rules_name_their_key() {
    let cases = [
        ("loss = 1.5", "demo.loss"),
        ("burst-start = -0.1", "demo.burst-start"),
        ("burst-length = 0.5", "demo.burst-length"),
        ("jitter-us = -1", "demo.jitter-us"),
        ("delay-us = inf", "demo.delay-us"),
        ("duration-s = 0", "demo.duration-s"),
        ("trace = \"no/such/trace.txt\"", "demo.trace"),
    ];
    for (line, field) in cases {
        assert_eq!(field_of(&adding("demo", line)), field);
    }
}

#[test]
fn unknown_keys_are_refused_by_name() {
    for (section, key) in [
        ("gateway", "turbo"),
        ("services", "extra-in"),
        ("operator.safety", "torque-limit"),
        ("recording", "compress"),
    ] {
        match parse(&adding(section, &format!("{key} = 1"))) {
            Err(ConfigError::Parse { message, .. }) => assert!(message.contains(key), "{message}"),
            other => panic!("{key}: expected a parse error, got {other:?}"),
        }
    }
}

#[test]
fn the_summary_names_what_will_run() {
    let c = parse(&adding("recording", "enabled = true")).expect("valid");
    let text = c.summary();
    for needle in [
        "period 1000 us",
        "deadline slack 1500 us",
        "500 ms of silence",
        "`t/operator/in` -> `t/operator/out`",
        "no/such/bundle -- absent (no bundle.json), left out",
        "2. online GP",
        "3. zero-order hold",
        "hold after 50 substitutes in a row",
        "0 after 200 ms",
        "recording  to /etc/tactile/recordings",
        "prometheus off",
    ] {
        assert!(text.contains(needle), "`{needle}` not in\n{text}");
    }
    assert!(!text.contains("PredictorSpec"), "{text}");
}

#[test]
fn realtime_settings_are_off_by_default_and_checked_when_given() {
    let c = parse(MINIMAL).expect("minimal");
    assert_eq!(c.realtime, RealtimeConfig::default());
    let c = parse(&adding(
        "gateway",
        "forwarding-cpus = [0, 0]\nworker-cpus = [0]\nrealtime-priority = 80\nlock-memory = true",
    ))
    .expect("valid");
    assert_eq!(c.realtime.forwarding_cpus, [0]);
    assert_eq!(c.realtime.fifo_priority, Some(80));
    assert!(c.realtime.lock_memory);
    assert!(!c.realtime.predictor_thread);
    let c = parse(&adding("gateway", "predictor-thread = true")).expect("valid");
    assert!(c.realtime.predictor_thread);
    let refused = parse(&adding("gateway", "predictor-thread = 1")).unwrap_err();
    assert!(
        refused.to_string().contains("predictor-thread"),
        "{refused}"
    );
    assert_eq!(
        field_of(&adding("gateway", "forwarding-cpus = [100000]")),
        "gateway.forwarding-cpus"
    );
    assert_eq!(
        field_of(&adding("gateway", "worker-cpus = [100000]")),
        "gateway.worker-cpus"
    );
    assert_eq!(
        field_of(&adding("gateway", "realtime-priority = 100")),
        "gateway.realtime-priority"
    );
    assert!(matches!(
        parse(&adding("gateway", "realtime-priority = -1")),
        Err(ConfigError::Parse { .. }) | Err(ConfigError::Invalid { .. })
    ));
}

#[test]
fn a_chain_selecting_online_is_described_and_its_half_life_checked() {
    let c = parse(&adding(
        "operator.predictor",
        "select = \"lowest-error\"\nhalf-life = 50",
    ))
    .expect("valid");
    let text = c.summary();
    assert!(
        text.contains(
            "per channel the member with the lowest recent error (half-life 50 substitutes)"
        ),
        "{text}"
    );
    assert!(
        c.operator
            .predictor
            .check(&c.operator.params.schema)
            .is_ok()
    );
    let weighted =
        parse(&adding("operator.predictor", "select = \"inverse-error\"")).expect("valid");
    let text = weighted.summary();
    assert!(
        text.contains("inverse-error weighted mean") && text.contains("half-life 200"),
        "{text}"
    );
    let stacked = parse(&adding("operator.predictor", "select = \"stacked\"")).expect("valid");
    let text = stacked.summary();
    assert!(
        text.contains("combination about the last one fitted to the late truths"),
        "{text}"
    );
    let bad = adding(
        "operator.predictor",
        "select = \"lowest-error\"\nhalf-life = 0",
    );
    let err = match parse(&bad) {
        Ok(c) => c
            .operator
            .predictor
            .check(&c.operator.params.schema)
            .unwrap_err()
            .to_string(),
        Err(e) => e.to_string(),
    };
    assert!(err.contains("half-life"), "{err}");
}
