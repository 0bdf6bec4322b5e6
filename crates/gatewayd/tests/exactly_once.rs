//! Under 30 % Bernoulli loss plus bursts, every sequence number reaches the
//! receiving peer exactly once, in order, real or flagged PREDICTED, and
//! every force inside the envelope.

mod harness;

use std::path::Path;

use harness::stream::{check_both_ways, impaired_args};
use harness::viewer::repo;
use harness::{Proc, Scene, read_rows};
use tactile_signal::PredictorId;

fn exactly_once(name: &str, wait: &str, overrides: &[(&str, &str)]) {
    exactly_once_with(name, wait, overrides, |_| {}, |_, _| {});
}

/// The run of [`exactly_once`], with `edit` given the config file first and
/// `during` the gateway while the peers stream; the scene is returned for
/// further checks.
fn exactly_once_with(
    name: &str,
    wait: &str,
    overrides: &[(&str, &str)],
    edit: impl FnOnce(&Path),
    during: impl FnOnce(&Scene, &mut Proc),
) -> Scene {
    let scene = Scene::new(&format!("exactly-once-{name}"));
    let config = scene.config(wait, overrides);
    edit(&config);
    let mut gw = scene.gateway(&config);
    let d = scene.dir.display().to_string();
    let mut op_args = impaired_args("11");
    op_args.extend([
        format!("--record={d}/operator_rx.npy"),
        format!("--record-sent={d}/operator_tx.npy"),
    ]);
    let mut rb_args = impaired_args("12");
    rb_args.extend([
        format!("--record={d}/robot_rx.npy"),
        format!("--record-sent={d}/robot_tx.npy"),
    ]);
    let op_refs: Vec<&str> = op_args.iter().map(String::as_str).collect();
    let rb_refs: Vec<&str> = rb_args.iter().map(String::as_str).collect();
    let mut robot = scene.peer(&config, "robot", &rb_refs);
    let mut operator = scene.peer(&config, "operator", &op_refs);
    during(&scene, &mut gw);
    scene.finish(&mut [&mut robot, &mut operator], &mut [&mut gw]);

    check_both_ways(&scene.dir);
    scene
}

#[test]
fn every_sequence_arrives_exactly_once_event_driven() {
    exactly_once("event", "event", &[]);
}

#[test]
fn every_sequence_arrives_exactly_once_spinning() {
    exactly_once("spin", "spin", &[]);
}

/// The same with both chains under `select = "stacked"`: every member
/// predicts every miss and the late truths refit the combination while the
/// stream runs.
#[test]
fn every_sequence_arrives_exactly_once_with_the_stacked_selection() {
    let members = r#"[{ kind = "linear" }, { kind = "zoh" }]
select = "stacked""#;
    exactly_once("stacked", "event", &[("members", members)]);
}

/// Each side's shipped ResNet bundle in front of linear extrapolation, as
/// in `edge.toml`, in place of the scene's chains, each on a predictor thread.
fn resnet_chains_on_threads(config: &Path) {
    let text = std::fs::read_to_string(config).unwrap();
    let mut side = None;
    let mut out = String::new();
    for line in text.lines() {
        if line == "[gateway]" {
            out += "[gateway]\npredictor-thread = true\n";
            continue;
        }
        if let Some(s) = line
            .strip_prefix('[')
            .and_then(|l| l.strip_suffix(".predictor]"))
        {
            side = Some(s.to_owned());
        }
        match &side {
            Some(s) if line.starts_with("members = ") => {
                let bundle = repo().join(format!("models/{s}-resnet"));
                out += &format!(
                    "members = [{{ kind = \"onnx\", bundle = {:?} }}, {{ kind = \"linear\" }}]\n",
                    bundle.display().to_string()
                );
                side = None;
            }
            _ => out += &format!("{line}\n"),
        }
    }
    std::fs::write(config, out).unwrap();
}

/// Whether both ResNet bundles are there (a message where not; under
/// CI=true they are required).
fn have_resnet_bundles() -> bool {
    let have = ["operator", "robot"].iter().all(|s| {
        repo()
            .join(format!("models/{s}-resnet/bundle.json"))
            .is_file()
    });
    if !have {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("the ResNet bundles in models/ are missing");
        }
        eprintln!("skipping: the ResNet bundles in models/ are missing");
    }
    have
}

/// Each direction's ResNet chain on its own predictor thread, reloaded
/// (SIGHUP) while the peers stream: the same exactly-once delivery, and the
/// substitutes the receivers get are the network's (what the thread
/// computed ahead).
#[test]
fn every_sequence_arrives_exactly_once_with_the_resnet_on_predictor_threads() {
    if !have_resnet_bundles() {
        return;
    }
    let reload = |scene: &Scene, gw: &mut Proc| {
        gw.wait_for_log(scene, "stream started");
        // The predictors run on threads of their own, one per direction.
        let tasks = format!("/proc/{}/task", gw.pid().expect("running"));
        let names: Vec<String> = std::fs::read_dir(tasks)
            .unwrap()
            .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("comm")).ok())
            .map(|n| n.trim().to_owned())
            .collect();
        for thread in ["pred-operator", "pred-robot"] {
            assert!(
                names.iter().any(|n| n == thread),
                "no {thread} in {names:?}"
            );
        }
        std::thread::sleep(std::time::Duration::from_millis(500));
        gw.signal(libc::SIGHUP);
        // One line per direction once the new threads are swapped in.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        while gw.log_text().matches("predictor reloaded").count() < 2 {
            assert!(
                std::time::Instant::now() < deadline,
                "no reload: {}",
                gw.log_text()
            );
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    };
    let scene = exactly_once_with(
        "predictor-thread",
        "event",
        &[],
        resnet_chains_on_threads,
        reload,
    );
    for received in ["robot_rx.npy", "operator_rx.npy"] {
        let rows = read_rows(&scene.dir.join(received));
        let by_resnet = rows
            .iter()
            .filter(|r| r.predictor == PredictorId::ResNet as u8)
            .count();
        assert!(
            by_resnet > 100,
            "{received}: {by_resnet} substitutes by the ResNet"
        );
    }
}
