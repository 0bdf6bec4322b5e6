//! The recorder on a really full filesystem: a 64 KiB tmpfs the test mounts
//! (root only; elsewhere the test says why it skips, and fails under CI).
//! Forwarding goes on without the recording, or the gateway exits non-zero,
//! as `recording.on-failure` says.

mod harness;

use std::path::{Path, PathBuf};
use std::process::Command;

use harness::{Scene, read_rows};

/// A tmpfs of `size` mounted at `dir`, unmounted on drop.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Result<Tmpfs, String> {
        std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir)
            .output()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if out.status.success() {
            Ok(Tmpfs(dir.to_owned()))
        } else {
            Err(String::from_utf8_lossy(&out.stderr).trim().to_owned())
        }
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// Mounts the scene's recording directory on a tiny tmpfs, or explains why not.
fn full_disk(scene: &Scene) -> Option<Tmpfs> {
    match Tmpfs::mount(&scene.dir.join("rec"), "64k") {
        Ok(m) => Some(m),
        Err(why) => {
            assert!(
                std::env::var("CI").as_deref() != Ok("true"),
                "CI=true: the full-disk test needs `mount -t tmpfs` (root): {why}"
            );
            eprintln!("skipping: cannot mount a tmpfs here ({why}); run as root");
            None
        }
    }
}

fn refs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn run(policy: &str) -> (Scene, bool, String, Option<Tmpfs>) {
    let scene = Scene::new(&format!("recorder-full-{policy}"));
    let mount = full_disk(&scene);
    let on_failure = format!("200\non-failure = \"{policy}\"\nrotate-size-mb = 0.01");
    let config = scene.config("event", &[("flush-interval-ms", &on_failure)]);
    let mut gw = scene.gateway(&config);
    let d = scene.dir.display().to_string();
    let args = |seed: &str, record: &str| {
        vec![
            "--samples".to_owned(),
            "3000".into(),
            "--seed".into(),
            seed.into(),
            "--wait-for-peers-s".into(),
            "60".into(),
            "--linger-ms".into(),
            "600".into(),
            format!("--record={d}/{record}"),
        ]
    };
    let (op, rb) = (args("1", "operator_rx.npy"), args("2", "robot_rx.npy"));
    let mut robot = scene.peer(&config, "robot", &refs(&rb));
    let mut operator = scene.peer(&config, "operator", &refs(&op));
    let _ = robot.wait(&scene);
    let _ = operator.wait(&scene);
    if policy == "keep-forwarding" {
        gw.signal(libc::SIGTERM);
    }
    let ok = gw.wait(&scene).success();
    let log = std::fs::read_to_string(scene.dir.join("gatewayd.log")).unwrap_or_default();
    (scene, ok, log, mount)
}

#[test]
fn a_full_disk_is_logged_at_once_and_forwarding_goes_on() {
    let (scene, ok, log, mount) = run("keep-forwarding");
    if mount.is_none() {
        return;
    }
    assert!(ok, "gatewayd failed\n{log}");
    assert!(log.contains("recording failed"), "{log}");
    assert!(log.contains("without a recording"), "{log}");
    // Every sequence still reached the robot.
    let rows = read_rows(&scene.dir.join("robot_rx.npy"));
    let last = rows.iter().map(|r| r.sequence).max().expect("rows");
    assert!(last >= 2999, "the robot stopped receiving at {last}");
    for pair in rows.windows(2) {
        assert!(pair[0].sequence < pair[1].sequence);
    }
}

#[test]
fn a_full_disk_stops_the_gateway_when_the_policy_says_exit() {
    let (_scene, ok, log, mount) = run("exit");
    if mount.is_none() {
        return;
    }
    assert!(!ok, "gatewayd exited 0 after its recording failed\n{log}");
    assert!(log.contains("recording failed"), "{log}");
}
