use std::path::Path;
use std::process::Command;

use tactile_signal::{
    CHANNELS_METADATA, JSON_SCHEMA_ENCODING, JsonSchema, PredictorId, Recorder, RecorderOptions,
    RecordingCompression, RecordingError, RotatingRecorder, RotationPolicy, SAMPLE_ENCODING,
    SAMPLE_LAYOUT, SAMPLE_SCHEMA_ENCODING, SAMPLE_TYPE_NAME, Sample, SampleFlags, SampleTopic,
    Schema, Side, read_recording, sample_schema,
};

fn sample(side: Side, seq: u64) -> Sample {
    let values: Vec<f64> = (0..9)
        .map(|c| (seq as f64 * 0.001 + c as f64).sin())
        .collect();
    Sample::real(side, seq, 1_000_000 * seq + 17, &values).unwrap()
}

/// One second at 1 kHz: both sides in and out, every 7th output predicted,
/// an event per 100 ms and stats per 250 ms.
fn record(path: &Path, options: &RecorderOptions, finish: bool) {
    let mut rec = Recorder::create(path, options).unwrap();
    for seq in 0..1000u64 {
        let now = 5_000_000_000 + seq * 1_000_000;
        for side in Side::ALL {
            let s = sample(side, seq);
            rec.write_sample(SampleTopic::new(side, true), now + 300_000, &s)
                .unwrap();
            let out = if seq % 7 == 0 {
                Sample::predicted(
                    side,
                    seq,
                    s.source_time_ns,
                    PredictorId::Gp,
                    s.values(),
                    &[0.01; 9],
                )
                .unwrap()
            } else {
                s
            };
            rec.write_sample(SampleTopic::new(side, false), now + 500_000, &out)
                .unwrap();
        }
        if seq % 100 == 0 {
            rec.write_event(now, &serde_json::json!({"kind": "tick", "seq": seq}))
                .unwrap();
        }
        if seq % 250 == 0 {
            rec.write_stats(now, &serde_json::json!({"published": seq * 2}))
                .unwrap();
        }
    }
    if finish {
        rec.finish().unwrap();
    } else {
        rec.flush().unwrap();
        // Dropped without finish: no summary or footer, as after a crash.
        std::mem::forget(rec);
    }
}

#[test]
fn a_recording_round_trips_every_topic_for_each_compression() {
    let dir = tempfile::tempdir().unwrap();
    for compression in [
        RecordingCompression::None,
        RecordingCompression::Zstd,
        RecordingCompression::Lz4,
    ] {
        let path = dir.path().join(format!("{compression:?}.mcap"));
        let options = RecorderOptions {
            compression,
            chunk_size: 64 * 1024,
            ..RecorderOptions::default()
        };
        record(&path, &options, true);
        let rec = read_recording(&path).unwrap();
        assert!(rec.complete);
        for topic in SampleTopic::ALL {
            let samples = rec.samples(topic);
            assert_eq!(samples.len(), 1000, "{topic:?}");
            for (seq, r) in samples.iter().enumerate() {
                let expected = sample(topic.side(), seq as u64);
                assert_eq!(r.value.values(), expected.values());
                assert_eq!(r.publish_time_ns, expected.source_time_ns);
            }
        }
        let out = rec.samples(SampleTopic::RobotOut);
        assert!(
            out[14]
                .value
                .sample_flags()
                .contains(SampleFlags::PREDICTED)
        );
        assert_eq!(out[14].value.predictor_id(), Some(PredictorId::Gp));
        assert_eq!(out[15].value, sample(Side::Robot, 15));
        assert_eq!(rec.events.len(), 10);
        assert_eq!(rec.events[3].value["seq"], 300);
        assert_eq!(rec.stats.len(), 4);
        assert!(rec.other_topics.is_empty());

        let trace = rec
            .trace(
                SampleTopic::OperatorIn,
                &Schema::paper_default(Side::Operator),
                1000.0,
            )
            .unwrap();
        assert_eq!(trace.len(), 1000);
        assert_eq!(trace.row(999), sample(Side::Operator, 999).values());
    }
}

#[test]
fn a_recording_cut_off_by_a_crash_keeps_everything_up_to_the_last_flush() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("crash.mcap");
    let options = RecorderOptions {
        compression: RecordingCompression::Zstd,
        // Large chunks: only the time-based flush (every 100 ms of log time)
        // and the final explicit flush close them.
        chunk_size: 64 << 20,
        flush_interval_ns: 100_000_000,
        ..RecorderOptions::default()
    };
    record(&path, &options, false);
    let rec = read_recording(&path).unwrap();
    assert!(!rec.complete);
    assert_eq!(rec.samples(SampleTopic::OperatorOut).len(), 1000);

    // Chop the file mid-chunk: what precedes the last whole flush survives.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let rec = read_recording(&cut).unwrap();
    assert!(!rec.complete);
    let n = rec.samples(SampleTopic::RobotIn).len();
    assert!((500..1000).contains(&n), "{n}");
    // Losing at most one flush interval (100 samples) beyond the cut's share.
    let last = rec.samples(SampleTopic::RobotIn).last().unwrap();
    assert_eq!(last.value.sequence as usize, n - 1);
}

/// Offsets of the top-level chunk records (opcode 0x06) of an MCAP file.
fn chunk_offsets(bytes: &[u8]) -> Vec<usize> {
    let u64_at = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
    let mut chunks = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() - 8 {
        if bytes[at] == 0x06 {
            chunks.push(at);
        }
        at += 9 + u64_at(at + 1);
    }
    chunks
}

#[test]
fn a_record_overrunning_its_uncompressed_chunk_is_refused_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let options = RecorderOptions {
        compression: RecordingCompression::None,
        chunk_size: 64 << 10,
        ..RecorderOptions::default()
    };
    record(&path, &options, true);
    let mut bytes = std::fs::read(&path).unwrap();
    let chunks = chunk_offsets(&bytes);
    assert!(chunks.len() > 2, "{} chunks", chunks.len());
    // The second chunk's first inner record claims the whole records field
    // plus one byte: what the fuzzer's one-byte change did.
    let chunk = chunks[1];
    let records_len_at = chunk + 9 + 8 + 8 + 8 + 4 + 4;
    let records_len = u64::from_le_bytes(
        bytes[records_len_at..records_len_at + 8]
            .try_into()
            .unwrap(),
    );
    let first_len_at = records_len_at + 8 + 1;
    bytes[first_len_at..first_len_at + 8].copy_from_slice(&(records_len - 8).to_le_bytes());
    let damaged = dir.path().join("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();
    match read_recording(&damaged) {
        Err(RecordingError::Overrun { offset, .. }) => assert_eq!(offset, chunk),
        other => panic!("expected Overrun, got {other:?}"),
    }

    // A chunk claiming to run past the end of the file, its first record
    // claiming nearly 2^64 bytes (the reader would add 9 to it).
    let mut huge = std::fs::read(&path).unwrap();
    huge[chunk + 1..chunk + 9].copy_from_slice(&(u64::MAX - 100).to_le_bytes());
    huge[first_len_at..first_len_at + 8].copy_from_slice(&(u64::MAX - 3).to_le_bytes());
    let too_long = dir.path().join("too-long.mcap");
    std::fs::write(&too_long, &huge).unwrap();
    assert!(matches!(
        read_recording(&too_long),
        Err(RecordingError::Overrun { offset, .. }) if offset == chunk
    ));

    // Cut short after the damage, as by a crash: everything before it reads.
    std::fs::write(&damaged, &bytes[..chunks[2]]).unwrap();
    let rec = read_recording(&damaged).unwrap();
    assert!(!rec.complete);
    let n = rec.samples(SampleTopic::OperatorIn).len();
    assert!((1..1000).contains(&n), "{n}");
}

#[test]
fn a_rotating_recorder_starts_new_files_by_size() {
    let dir = tempfile::tempdir().unwrap();
    let policy = RotationPolicy {
        max_bytes: Some(100 * 1024),
        max_duration_ns: None,
    };
    let mut rec =
        RotatingRecorder::new(dir.path(), "gw", RecorderOptions::default(), policy).unwrap();
    for seq in 0..1000u64 {
        rec.write_sample(
            SampleTopic::OperatorIn,
            seq * 1_000_000,
            &sample(Side::Operator, seq),
        )
        .unwrap();
    }
    let files = rec.finish().unwrap();
    // 1000 × (288 + 31) bytes ≈ 312 KiB → 4 files of ≥ 100 KiB, the last partial.
    assert_eq!(files.len(), 4, "{files:?}");
    let mut seqs = Vec::new();
    for f in &files {
        let r = read_recording(f).unwrap();
        assert!(r.complete);
        seqs.extend(
            r.samples(SampleTopic::OperatorIn)
                .iter()
                .map(|s| s.value.sequence),
        );
    }
    assert_eq!(seqs, (0..1000).collect::<Vec<_>>());
}

/// The schema records a viewer needs: the ROS 1 layout on every sample
/// topic, each side's channel names in its metadata (read back by
/// [`read_recording`]), and the JSON Schemas given for `/events` and `/stats`;
/// a JSON topic without one has schema id 0, as before.
#[test]
fn a_recording_carries_its_schemas_and_channel_names() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("schemas.mcap");
    let names: Vec<String> = Schema::paper_default(Side::Operator)
        .names()
        .map(str::to_owned)
        .collect();
    let options = RecorderOptions {
        channel_names: [names.clone(), vec!["a".into(), "b".into()]],
        stats_schema: Some(JsonSchema {
            name: "test.Stats".into(),
            schema: r#"{"type":"object"}"#.into(),
        }),
        ..RecorderOptions::default()
    };
    record(&path, &options, true);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut seen = 0;
    for channel in summary.channels.values() {
        let schema = channel.schema.as_deref();
        match channel.topic.as_str() {
            "/events" => assert!(schema.is_none()),
            "/stats" => {
                let schema = schema.unwrap();
                assert_eq!(
                    (schema.name.as_str(), schema.encoding.as_str()),
                    ("test.Stats", JSON_SCHEMA_ENCODING)
                );
                assert_eq!(&*schema.data, br#"{"type":"object"}"#);
            }
            topic => {
                let schema = schema.unwrap();
                assert_eq!(channel.message_encoding, SAMPLE_ENCODING, "{topic}");
                let (side, expected) = if topic.starts_with("/operator") {
                    (Side::Operator, names.join(","))
                } else {
                    (Side::Robot, "a,b".into())
                };
                let named = sample_schema(side, &channel_names(&expected));
                assert_eq!(
                    (schema.name.as_str(), schema.encoding.as_str()),
                    (named.name.as_str(), SAMPLE_SCHEMA_ENCODING)
                );
                assert_eq!(&*schema.data, named.definition.as_bytes());
                let fields = match side {
                    Side::Operator => "float64 f_z\nfloat64[7] unused\n",
                    Side::Robot => "float64 a\nfloat64 b\nfloat64[14] unused\n",
                };
                assert!(named.definition.contains(fields), "{}", named.definition);
                assert_eq!(channel.metadata[CHANNELS_METADATA], expected, "{topic}");
            }
        }
        seen += 1;
    }
    assert_eq!(seen, 6);
    let read = read_recording(&path).unwrap();
    assert_eq!(
        read.channel_names,
        [names, vec!["a".to_owned(), "b".to_owned()]]
    );
}

fn channel_names(joined: &str) -> Vec<String> {
    joined.split(',').map(str::to_owned).collect()
}

/// Without channel names, every sample topic has the unnamed layout.
#[test]
fn without_channel_names_the_sample_topics_have_the_unnamed_layout() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("unnamed.mcap");
    record(&path, &RecorderOptions::default(), true);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let samples = summary
        .channels
        .values()
        .filter(|c| c.message_encoding == SAMPLE_ENCODING);
    for channel in samples {
        let schema = channel.schema.as_deref().unwrap();
        assert_eq!(schema.name, SAMPLE_TYPE_NAME);
        assert_eq!(&*schema.data, SAMPLE_LAYOUT.as_bytes());
    }
}

#[test]
fn a_missing_recording_names_the_file() {
    let err = read_recording("/nonexistent/x.mcap").unwrap_err();
    assert!(err.to_string().contains("/nonexistent/x.mcap"));
}

/// The Python `mcap` reader (the analysis side) opens our files and decodes
/// the samples with the documented struct layout.
#[test]
fn the_python_mcap_reader_decodes_our_recordings() {
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    let has_mcap = python.exists()
        && Command::new(&python)
            .args(["-c", "import mcap, zstandard"])
            .status()
            .is_ok_and(|s| s.success());
    if !has_mcap {
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!(
                "{} with the mcap package is required when CI=true",
                python.display()
            );
        }
        eprintln!("skipping: no {} with the mcap package", python.display());
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("py.mcap");
    record(&path, &RecorderOptions::default(), true);
    let script = format!(
        r#"
import json, struct, sys
from mcap.reader import make_reader
counts = {{}}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    for schema, channel, message in reader.iter_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        if channel.topic == "/robot/out" and counts[channel.topic] == 15:
            assert channel.message_encoding == "{SAMPLE_ENCODING}", channel.message_encoding
            assert schema.name == "{SAMPLE_TYPE_NAME}", schema.name
            f = struct.unpack("<HBBII4xQQ16d16d", message.data)
            version, side, predictor, flags, count, seq, t = f[:7]
            assert (version, side, predictor, flags, count, seq) == (1, 1, 3, 2, 9, 14), f[:7]
            assert abs(f[7 + 8] - __import__("math").sin(0.014 + 8)) < 1e-15
            assert f[7 + 16] == 0.01
        if channel.topic == "/events":
            json.loads(message.data)
print(json.dumps(counts, sort_keys=True))
"#
    );
    let out = Command::new(&python)
        .arg("-c")
        .arg(script)
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let counts: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        counts,
        serde_json::json!({"/events": 10, "/operator/in": 1000, "/operator/out": 1000,
                           "/robot/in": 1000, "/robot/out": 1000, "/stats": 4})
    );
}

#[test]
fn a_recording_is_private_and_never_overwrites_an_existing_file() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("private.mcap");
    let options = RecorderOptions::default();
    Recorder::create(&path, &options)
        .unwrap()
        .finish_synced()
        .unwrap();
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    let before = std::fs::read(&path).unwrap();
    let again = Recorder::create(&path, &options);
    assert!(
        matches!(&again, Err(RecordingError::Io { source, .. }) if source.kind() == std::io::ErrorKind::AlreadyExists),
        "{again:?}"
    );
    assert_eq!(
        std::fs::read(&path).unwrap(),
        before,
        "the file was touched"
    );
    let shared = dir.path().join("shared.mcap");
    Recorder::create(
        &shared,
        &RecorderOptions {
            mode: 0o640,
            ..options
        },
    )
    .unwrap()
    .finish_synced()
    .unwrap();
    let mode = std::fs::metadata(&shared).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o640 & !umask());
}

/// The process umask (read by setting and restoring it is racy; the
/// default of 022 is assumed unless /proc says otherwise).
fn umask() -> u32 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("Umask:"))
                .and_then(|v| u32::from_str_radix(v.trim(), 8).ok())
        })
        .unwrap_or(0o022)
}

#[test]
fn an_in_topic_reads_back_in_sequence_order_with_its_gaps_counted() {
    let dir = std::env::temp_dir().join(format!("tactile-received-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("gaps.mcap");
    let mut rec = Recorder::create(&path, &RecorderOptions::default()).unwrap();
    let one = |seq: u64, v: f64| {
        Sample::real(Side::Robot, seq, 1_000_000 * seq, &[v, 2.0 * v, 0.0]).unwrap()
    };
    // 4 before 3 (late), 3 twice, 6 and 7 lost, 10 arrives as NaN (the
    // values stay inside the one-DOF schema's 10 m position limit).
    let arrivals = [
        (0, 0.0),
        (1, 1.0),
        (2, 2.0),
        (4, 4.0),
        (3, 3.0),
        (3, 3.0),
        (5, 5.0),
    ];
    let tail = [(8, 8.0), (9, 9.0), (10, f64::NAN), (11, 1.5)];
    for (i, &(seq, v)) in arrivals.iter().chain(&tail).enumerate() {
        rec.write_sample(SampleTopic::RobotIn, 1_000 * i as u64, &one(seq, v))
            .unwrap();
    }
    rec.finish().unwrap();
    let schema = Schema::one_dof(Side::Robot);
    let got = read_recording(&path)
        .unwrap()
        .received_trace(SampleTopic::RobotIn, &schema, None)
        .unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let firsts: Vec<f64> = got.trace.rows().map(|r| r[0]).collect();
    assert_eq!(firsts, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 8.0, 9.0, 1.5]);
    assert_eq!(got.gaps, [6, 8]);
    assert_eq!((got.missing, got.duplicates, got.rejected), (3, 1, 1));
    assert_eq!(got.trace.rate_hz, 1000.0);
}

#[test]
fn forged_lengths_and_short_records_the_fuzzer_found_are_errors_not_aborts() {
    // Each was an abort or a panic in mcap 0.26's reader: a record inside a
    // zstd chunk claiming a huge length (reserved before reading), and an
    // attachment too short for its CRC (sliced past its end).
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/recording");
    for name in [
        "compressed-record-length-a",
        "compressed-record-length-b",
        "short-attachment",
    ] {
        let path = corpus.join(name);
        assert!(path.exists(), "{} is missing", path.display());
        let dir = tempfile::tempdir().unwrap();
        let copy = dir.path().join("in.mcap");
        std::fs::copy(&path, &copy).unwrap();
        if let Ok(recording) = read_recording(&copy) {
            assert!(!recording.complete, "{name} has no footer");
        }
        // Finished with its end magic, the same file is refused, not read.
        let mut bytes = std::fs::read(&copy).unwrap();
        bytes.extend_from_slice(b"\x89MCAP0\r\n");
        std::fs::write(&copy, &bytes).unwrap();
        assert!(read_recording(&copy).is_err(), "{name} with an end magic");
    }
}
