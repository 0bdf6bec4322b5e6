//! Writes the seed inputs of every fuzz target into `fuzz/corpus/<target>/`
//! (or the directory given as the first argument): small real inputs made
//! by the project's own writers, so the fuzzer starts from files that parse.
//!
//!     cargo run -p tactile-fuzzing --example seed_corpus

use std::io::Cursor;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use tactile_signal::{
    Delimiter, PredictorId, Recorder, RecorderOptions, RecordingCompression, Sample, SampleTopic,
    Schema, Side, Trace, TracePair, write_client_server, write_delimited, write_npy,
};

fn main() -> Result<()> {
    let root = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus"));
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let put = |target: &str, name: &str, bytes: &[u8]| -> Result<()> {
        let dir = root.join(target);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        std::fs::write(dir.join(name), bytes).with_context(|| format!("writing {target}/{name}"))
    };
    let scratch = tempfile::tempdir()?;

    let operator = trace(Schema::paper_default(Side::Operator), 8);
    let robot = trace(Schema::paper_default(Side::Robot), 8);
    put(
        "wire",
        "real",
        &Sample::real(Side::Operator, 7, 7_000_000, operator.row(0))?.to_le_bytes(),
    )?;
    let predicted = Sample::predicted(
        Side::Robot,
        8,
        8_000_000,
        PredictorId::Gp,
        robot.row(1),
        &[0.01; 9],
    )?;
    put("wire", "predicted", &predicted.to_le_bytes())?;

    let edge = std::fs::read(repo.join("edge.toml")).context("reading edge.toml")?;
    put("config", "edge.toml", &edge)?;

    put("iotactilesim", "sDB.txt", iotactilesim_log().as_bytes())?;

    let csv = scratch.path().join("trace.csv");
    write_delimited(&operator, &csv, Delimiter::Comma)?;
    put("delimited", "time_ns.csv", &std::fs::read(&csv)?)?;
    let one_dof = trace(Schema::one_dof(Side::Robot), 6);
    put("delimited", "time_s.csv", timed_csv(&one_dof).as_bytes())?;

    let npy = scratch.path().join("trace.npy");
    write_npy(&operator, &npy)?;
    put("npy", "paper.npy", &std::fs::read(&npy)?)?;
    write_npy(&trace(Schema::one_dof(Side::Operator), 5), &npy)?;
    put("npy", "one_dof.npy", &std::fs::read(&npy)?)?;

    let (client, server) = (
        scratch.path().join("Client.csv"),
        scratch.path().join("Server.csv"),
    );
    write_client_server(
        &TracePair::new(operator.clone(), robot.clone())?,
        &client,
        &server,
        250,
    )?;
    let mut pair = std::fs::read(&client)?;
    pair.push(0);
    pair.extend(std::fs::read(&server)?);
    put("client_server", "pair", &pair)?;

    for (name, compression) in [
        ("uncompressed", RecordingCompression::None),
        ("zstd", RecordingCompression::Zstd),
    ] {
        put(
            "recording",
            name,
            &recording(&operator, &robot, compression)?,
        )?;
    }

    let model = repo.join("models/operator-fc");
    let mut bundle = std::fs::read(model.join("bundle.json")).context("reading the FC bundle")?;
    let mut golden: serde_json::Value =
        serde_json::from_slice(&std::fs::read(model.join("golden.json"))?)?;
    golden["cases"]
        .as_array_mut()
        .context("golden cases")?
        .truncate(1);
    bundle.push(0);
    bundle.extend(serde_json::to_vec(&golden)?);
    put("bundle", "operator-fc", &bundle)?;

    // Structured bytes with no meaning yet: the fuzzer finds valid knobs
    // within seconds, and these give it a few lengths to start from.
    for (i, len) in [64usize, 512, 2048].into_iter().enumerate() {
        let bytes: Vec<u8> = (0..len).map(|k| (k * 37 + i * 11 + k / 7) as u8).collect();
        put("direction", &format!("pattern-{len}"), &bytes)?;
    }
    Ok(())
}

/// `rows` samples of a smooth signal inside every channel's limit, at 1 kHz.
fn trace(schema: Schema, rows: usize) -> Trace {
    let n = schema.len();
    let data = (0..rows * n)
        .map(|k| 0.1 * ((k / n) as f64 * 0.3 + (k % n) as f64).sin())
        .collect();
    Trace::new(schema, 1000.0, 1_000_000, data).expect("a valid trace")
}

/// A few lines shaped like the IoTactileSim log (made up, not copied).
fn iotactilesim_log() -> String {
    let mut text = "time\tSF_x\tSF_y\tSF_z\tMV_x\tMV_y\tMV_z\tMP_x\tMP_y\tMP_z\n".to_owned();
    for t in 0..6 {
        let x = 0.01 * t as f64;
        text.push_str(&format!(
            "{}\t{:.6}\t0.000000\t{:.6}\t{:.6}\t0.000000\t0.000000\t{:.6}\t-0.450000\t1.980000\n",
            1001 + t,
            0.2 * x,
            -0.1 * x,
            x,
            -0.4 + x
        ));
    }
    text
}

/// `trace` as comma-separated text with a `time_s` column.
fn timed_csv(trace: &Trace) -> String {
    let mut text = format!(
        "time_s,{}\n",
        trace.schema.names().collect::<Vec<_>>().join(",")
    );
    for (i, row) in trace.rows().enumerate() {
        let values: Vec<String> = row.iter().map(f64::to_string).collect();
        text.push_str(&format!("{},{}\n", i as f64 * 1e-3, values.join(",")));
    }
    text
}

/// A recording of both sides' in and out topics, an event and a stats record.
fn recording(
    operator: &Trace,
    robot: &Trace,
    compression: RecordingCompression,
) -> Result<Vec<u8>> {
    let options = RecorderOptions {
        compression,
        chunk_size: 1024,
        ..RecorderOptions::default()
    };
    let mut recorder = Recorder::new(Cursor::new(Vec::new()), &options)?;
    for k in 0..operator.len() {
        let t = 1_000_000 * k as u64;
        for (trace, side) in [(operator, Side::Operator), (robot, Side::Robot)] {
            let sample = Sample::real(side, k as u64, t, trace.row(k))?;
            recorder.write_sample(SampleTopic::new(side, true), t, &sample)?;
            recorder.write_sample(SampleTopic::new(side, false), t + 1000, &sample)?;
        }
    }
    recorder.write_event(
        9_000_000,
        &serde_json::json!({"event": "session-start", "sequence": 0}),
    )?;
    recorder.write_stats(9_000_000, &serde_json::json!({"received": 8}))?;
    Ok(recorder.finish()?.into_inner())
}
