//! Recordings as a viewer reads them: `make demo`'s recording opened by the
//! readers Foxglove itself uses (tools/viewer-check: @mcap/core's indexed
//! reader, Foxglove's ROS 1 decoder, a JSON Schema validator) in Node.js,
//! and what they decode compared with the Rust reader's view of the file.

mod harness;

use std::process::Command;

use harness::Scene;
use harness::viewer::{repo, run_check, viewer_check};
use serde_json::Value;
use tactile_gatewayd::{EventKind, EventRecord, StatsSnapshot, json_schema};
use tactile_signal::{
    JsonSchema, Recorder, RecorderOptions, Sample, SampleTopic, Side, channel_fields,
    read_recording, sample_schema,
};

/// Runs gatewayd to its end; its standard output, once it exited 0.
fn gatewayd(command: &mut Command) -> Vec<u8> {
    let out = command.output().expect("run gatewayd");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// A sample as the checker prints it: u64 fields as decimal strings, each
/// `[f64; 16]` as the hex of its little-endian bytes (named or not), and
/// the names the schema gave `fields`.
fn as_decoded(s: &Sample, fields: &[String]) -> Value {
    let hex = |values: &[f64]| -> String {
        values
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .map(|b| format!("{b:02x}"))
            .collect()
    };
    serde_json::json!({
        "version": s.version, "side": s.side, "predictor": s.predictor, "flags": s.flags,
        "channel_count": s.channel_count, "reserved": s.reserved,
        "sequence": s.sequence.to_string(), "source_time_ns": s.source_time_ns.to_string(),
        "values": hex(&s.values), "variance": hex(&s.variance), "fields": fields,
    })
}

#[test]
fn a_demo_recording_opens_in_foxglove_readers_and_decodes_as_recorded() {
    let Some(checker) = viewer_check("check-recording.mjs") else {
        return;
    };
    let scene = Scene::new("viewer-demo");
    // `make demo`'s own configuration, with this test's names and directory.
    std::os::unix::fs::symlink(repo().join("models"), scene.dir.join("models")).unwrap();
    let n = &scene.name;
    let config = scene.dir.join("demo.toml");
    std::fs::write(
        &config,
        format!(
            r#"extends = "{edge}"
[gateway]
node-name = "{n}-gw"
{services}
[recording]
directory = "rec"
[metrics]
stats-interval-ms = 250
"#,
            edge = repo().join("edge.toml").display(),
            services = scene.services(),
        ),
    )
    .unwrap();
    gatewayd(
        Command::new(harness::GATEWAYD)
            .args(["--demo", "--demo-duration", "3", "--config"])
            .arg(&config)
            .current_dir(&scene.dir),
    );
    let files = scene.recordings();
    assert_eq!(files.len(), 1, "{files:?}");
    let (ok, report) = run_check(&checker, &[files[0].to_str().unwrap()]);
    assert!(ok, "{report:#}");
    assert_eq!(report["profile"], "tactile");

    let recording = read_recording(&files[0]).unwrap();
    let names = "p_x,p_y,p_z,v_x,v_y,v_z,f_x,f_y,f_z";
    // The schema names each channel, then the unused tail.
    let fields: Vec<String> = names
        .split(',')
        .chain(["unused"])
        .map(str::to_owned)
        .collect();
    let channels = report["channels"].as_array().unwrap();
    assert_eq!(channels.len(), 6, "{channels:#?}");
    for topic in SampleTopic::ALL {
        let c = channels
            .iter()
            .find(|c| c["topic"] == topic.topic())
            .unwrap();
        assert_eq!(c["messageEncoding"], "ros1", "{c}");
        assert_eq!(c["schemaEncoding"], "ros1msg", "{c}");
        let side = topic.side();
        let schema = sample_schema(side, &recording.channel_names[usize::from(side.as_u8())]);
        assert_eq!(c["schemaName"], schema.name.as_str(), "{c}");
        assert_eq!(c["metadata"]["channels"], names, "{c}");
        let ours = recording.samples(topic);
        assert!(!ours.is_empty(), "{topic:?}");
        let theirs = &report["samples"][topic.topic()];
        assert_eq!(theirs["count"], ours.len(), "{topic:?}");
        assert_eq!(
            theirs["first"],
            as_decoded(&ours[0].value, &fields),
            "{topic:?}"
        );
        assert_eq!(
            theirs["last"],
            as_decoded(&ours.last().unwrap().value, &fields),
            "{topic:?}"
        );
        let predicted = ours.iter().filter(|r| r.value.flags & 2 != 0).count();
        assert_eq!(theirs["predicted"], predicted, "{topic:?}");
    }
    assert!(
        report["samples"]["/robot/out"]["predicted"]
            .as_u64()
            .unwrap()
            > 0,
        "the demo's loss makes substitutes"
    );
    for (topic, schema, count) in [
        ("/events", "tactile.GatewayEvent.v1", recording.events.len()),
        ("/stats", "tactile.StatsSnapshot.v1", recording.stats.len()),
    ] {
        let c = channels.iter().find(|c| c["topic"] == topic).unwrap();
        assert_eq!(c["messageEncoding"], "json", "{c}");
        assert_eq!(c["schemaEncoding"], "jsonschema", "{c}");
        assert_eq!(c["schemaName"], schema, "{c}");
        assert!(count > 0, "{topic}");
        assert_eq!(c["count"], count, "{c}");
    }
    assert_eq!(
        recording.channel_names[usize::from(Side::Robot.as_u8())].join(","),
        names
    );
    every_layout_path_resolves(&recording);
}

/// Every path of the shipped layout names a recorded topic and a field its
/// messages have: a sample channel below the schema's count, a `/stats`
/// member present in the snapshots.
fn every_layout_path_resolves(recording: &tactile_signal::Recording) {
    let layout: Value = serde_json::from_str(
        &std::fs::read_to_string(repo().join("deploy/foxglove-layout.json")).unwrap(),
    )
    .unwrap();
    let mut paths = Vec::new();
    for panel in layout["configById"].as_object().unwrap().values() {
        for p in panel["paths"].as_array().into_iter().flatten() {
            paths.push(p["value"].as_str().unwrap().to_owned());
        }
        if let Some(topic) = panel["topicPath"].as_str() {
            assert_eq!(topic, "/events");
        }
    }
    assert_eq!(paths.len(), 2 * 9 * 3 + 2 * 10, "{paths:#?}");
    let stats = &recording.stats.last().expect("stats").value;
    for path in &paths {
        let (topic, fields) = path.split_at(path.find(['.', '{']).unwrap());
        if let Some(sample_topic) = SampleTopic::ALL.into_iter().find(|t| t.topic() == topic) {
            // A channel by the field its side's schema gives it.
            let fields = fields.strip_prefix("{predictor!=0}").unwrap_or(fields);
            let field = fields
                .strip_prefix(".values.")
                .unwrap_or_else(|| panic!("{path}"));
            let names = &recording.channel_names[usize::from(sample_topic.side().as_u8())];
            let named = channel_fields(names).unwrap_or_else(|| panic!("{names:?}"));
            assert!(
                named.iter().any(|f| f == field),
                "{path}: not among {named:?}"
            );
            continue;
        }
        assert_eq!(topic, "/stats", "{path}");
        let mut at = stats;
        for part in fields.trim_start_matches('.').split('.') {
            let (name, index) = match part.split_once('[') {
                Some((name, i)) => (
                    name,
                    Some(i.trim_end_matches(']').parse::<usize>().unwrap()),
                ),
                None => (part, None),
            };
            at = at
                .get(name)
                .unwrap_or_else(|| panic!("{path}: no {name} in {at}"));
            if let Some(i) = index {
                at = at.get(i).unwrap_or_else(|| panic!("{path}: no [{i}]"));
            }
        }
    }
}

/// The committed layout is what `--foxglove-layout` makes of `edge.toml`.
#[test]
fn the_shipped_layout_is_the_one_edge_toml_makes() {
    let out = gatewayd(
        Command::new(harness::GATEWAYD)
            .arg("--config")
            .arg(repo().join("edge.toml"))
            .arg("--foxglove-layout"),
    );
    let made: Value = serde_json::from_slice(&out).unwrap();
    let shipped: Value = serde_json::from_str(
        &std::fs::read_to_string(repo().join("deploy/foxglove-layout.json")).unwrap(),
    )
    .unwrap();
    assert!(
        made == shipped,
        "deploy/foxglove-layout.json is stale: regenerate it with \
         `gatewayd --config edge.toml --foxglove-layout > deploy/foxglove-layout.json`"
    );
}

/// The checker is not a rubber stamp: a message its schema forbids and a
/// channel without a schema each fail it, by topic.
#[test]
fn the_checker_refuses_what_foxglove_could_not_decode() {
    let Some(checker) = viewer_check("check-recording.mjs") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.mcap");
    let options = RecorderOptions {
        stats_schema: Some(json_schema::<StatsSnapshot>("tactile.StatsSnapshot.v1")),
        events_schema: None,
        ..RecorderOptions::default()
    };
    let mut recorder = Recorder::create(&path, &options).unwrap();
    let sample = Sample::real(Side::Robot, 0, 1, &[0.5; 9]).unwrap();
    recorder
        .write_sample(SampleTopic::RobotIn, 1, &sample)
        .unwrap();
    recorder
        .write_stats(2, &serde_json::json!({"uptime_ns": "soon"}))
        .unwrap();
    recorder
        .write_event(3, &serde_json::json!({"event": "session-start"}))
        .unwrap();
    recorder.finish_synced().unwrap();
    let (ok, report) = run_check(&checker, &[path.to_str().unwrap()]);
    assert!(!ok, "{report:#}");
    let errors: Vec<&str> = report["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_str().unwrap())
        .collect();
    assert!(
        errors.iter().any(|e| e.starts_with("/stats #1:")),
        "{errors:?}"
    );
    assert!(
        errors.iter().any(|e| e.starts_with("/events: no schema")),
        "{errors:?}"
    );
    assert_eq!(report["samples"]["/robot/in"]["count"], 1);
}

/// The events schema describes what the gateway writes: every field of a
/// record with every detail set is a property of the schema.
#[test]
fn the_events_schema_names_every_field() {
    let JsonSchema { schema, .. } = json_schema::<EventRecord>("e");
    let schema: Value = serde_json::from_str(&schema).unwrap();
    let properties = schema["properties"].as_object().unwrap();
    let full = EventRecord {
        sequence: Some(1),
        resync: Some(true),
        last_sequence: Some(2),
        reason: Some("r".into()),
        message: Some("m".into()),
        rejected: Some(3),
        received: Some(4),
        predictor: Some("zoh".into()),
        publisher: Some("p".into()),
        previous: Some("q".into()),
        changes: Some(5),
        ..EventRecord::new(EventKind::Rejecting, Side::Robot, 6)
    };
    let written = full.to_json();
    let written = written.as_object().unwrap();
    assert_eq!(written.len(), 14);
    for key in written.keys() {
        assert!(properties.contains_key(key), "{key}");
    }
}
