//! Real processes over iceoryx2 for the end-to-end tests: the gatewayd and
//! peer binaries of this package, unique service names per test, and a
//! watchdog that kills every child and fails the test instead of hanging.

#![allow(dead_code)]

pub mod certs;
pub mod sites;
pub mod stream;
pub mod viewer;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// No test here should come close; it only turns a hang into a failure.
pub const WATCHDOG: Duration = Duration::from_secs(180);

pub const GATEWAYD: &str = env!("CARGO_BIN_EXE_gatewayd");
pub const PEER: &str = env!("CARGO_BIN_EXE_peer");

/// A scratch directory and a unique iceoryx2 namespace for one test.
pub struct Scene {
    pub name: String,
    pub dir: PathBuf,
    pub started: Instant,
}

impl Scene {
    pub fn new(test: &str) -> Scene {
        let name = format!("t{}-{test}", std::process::id());
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(&name);
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).expect("scratch dir");
        Scene {
            name,
            dir,
            started: Instant::now(),
        }
    }

    /// The `[services]` table of this test's iceoryx2 names.
    pub fn services(&self) -> String {
        let n = &self.name;
        format!(
            "[services]\noperator-in = \"{n}/operator/in\"\noperator-out = \"{n}/operator/out\"\n\
             robot-in = \"{n}/robot/in\"\nrobot-out = \"{n}/robot/out\"\nstats = \"{n}/stats\"\n"
        )
    }

    /// Writes a gateway config with this scene's service names; `extra`
    /// replaces whole `[gateway]` keys through simple line substitution.
    pub fn config(&self, wait: &str, overrides: &[(&str, &str)]) -> PathBuf {
        let mut text = format!(
            r#"
[gateway]
node-name = "{n}-gw"
sample-period-us = 1000
deadline-slack-us = 1500
stream-timeout-ms = 200
reorder-capacity = 64
score-window = 8192
wait = "{wait}"

{services}

{operator}
{robot}
[recording]
enabled = true
directory = "rec"
flush-interval-ms = 200

[metrics]
stats-interval-ms = 200
log-interval-s = 1
"#,
            n = self.name,
            services = self.services(),
            operator = side_tables("operator"),
            robot = side_tables("robot"),
        );
        for (key, value) in overrides {
            let prefix = format!("{key} = ");
            let lines: Vec<String> = text
                .lines()
                .map(|l| {
                    if l.starts_with(&prefix) {
                        format!("{key} = {value}")
                    } else {
                        l.to_owned()
                    }
                })
                .collect();
            text = lines.join("\n");
        }
        let path = self.dir.join("edge.toml");
        fs::write(&path, text).expect("write config");
        path
    }

    pub fn gateway(&self, config: &Path) -> Proc {
        Proc::spawn(
            "gatewayd",
            Command::new(GATEWAYD).arg("--config").arg(config),
            &self.dir.join("gatewayd.log"),
        )
    }

    /// A gateway logging to `<what>.log` (several gateways in one scene).
    pub fn gateway_named(&self, config: &Path, what: &str) -> Proc {
        self.gateway_named_with(config, what, &[])
    }

    /// The same with extra arguments.
    pub fn gateway_named_with(&self, config: &Path, what: &str, args: &[&str]) -> Proc {
        Proc::spawn(
            what,
            Command::new(GATEWAYD)
                .arg("--config")
                .arg(config)
                .args(args),
            &self.dir.join(format!("{what}.log")),
        )
    }

    /// `program args` run inside network namespace `netns` (as root), logging
    /// to `<what>.log`.
    pub fn in_netns(&self, netns: &str, what: &str, program: &str, args: &[&str]) -> Proc {
        Proc::spawn(
            what,
            Command::new("ip")
                .args(["netns", "exec", netns, program])
                .args(args),
            &self.dir.join(format!("{what}.log")),
        )
    }

    /// A gateway with extra arguments and environment variables.
    pub fn gateway_with(&self, config: &Path, args: &[&str], env: &[(&str, &Path)]) -> Proc {
        let mut cmd = Command::new(GATEWAYD);
        cmd.arg("--config").arg(config).args(args);
        for (key, value) in env {
            cmd.env(key, value);
        }
        Proc::spawn("gatewayd", &mut cmd, &self.dir.join("gatewayd.log"))
    }

    pub fn peer(&self, config: &Path, side: &str, args: &[&str]) -> Proc {
        Proc::spawn(
            side,
            Command::new(PEER)
                .arg("--config")
                .arg(config)
                .args([
                    "--side",
                    side,
                    "--node-name",
                    &format!("{}-{side}", self.name),
                ])
                .args(args),
            &self.dir.join(format!("{side}.log")),
        )
    }

    /// Waits for every peer to finish successfully, then stops every
    /// gateway with SIGTERM and waits for a clean exit.
    pub fn finish(&self, peers: &mut [&mut Proc], gateways: &mut [&mut Proc]) {
        for p in peers {
            p.wait_success(self);
        }
        for gw in gateways {
            gw.signal(libc::SIGTERM);
            gw.wait_success(self);
        }
    }

    pub fn remaining(&self) -> Duration {
        WATCHDOG.saturating_sub(self.started.elapsed())
    }

    pub fn recordings(&self) -> Vec<PathBuf> {
        let mut files: Vec<PathBuf> = fs::read_dir(self.dir.join("rec"))
            .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default();
        files.retain(|p| p.extension().is_some_and(|e| e == "mcap"));
        files.sort();
        files
    }
}

/// A side's tables in [`Scene::config`]: both sides are alike.
fn side_tables(side: &str) -> String {
    format!(
        r#"[{side}]
[{side}.predictor]
kind = "chain"
members = [{{ kind = "linear" }}, {{ kind = "zoh" }}]
[{side}.safety]
max-predictions = 50
recover-samples = 1
variance-limit = 1000.0
force-ramp-ms = 100
release-ramp-ms = 1
position-limit = 10.0
velocity-limit = 100.0
force-limit = 20.0
position-step = 20.0
velocity-step = 200.0
force-step = 40.0
"#
    )
}

/// A child process killed on drop.
pub struct Proc {
    pub what: String,
    pub child: Option<Child>,
    pub log: PathBuf,
}

impl Proc {
    fn spawn(what: &str, cmd: &mut Command, log: &Path) -> Proc {
        let out = fs::File::create(log).expect("log file");
        let err = out.try_clone().expect("log file");
        let child = cmd
            .stdout(Stdio::from(out))
            .stderr(Stdio::from(err))
            .spawn()
            .unwrap_or_else(|e| panic!("spawning {what}: {e}"));
        Proc {
            what: what.to_owned(),
            child: Some(child),
            log: log.to_owned(),
        }
    }

    /// The child's pid; `None` once it has been waited for (its pid may
    /// then belong to another process, and 0 would name our own group).
    pub fn pid(&self) -> Option<i32> {
        self.child.as_ref().map(|c| c.id() as i32)
    }

    pub fn signal(&self, signal: i32) {
        let pid = self
            .pid()
            .unwrap_or_else(|| panic!("{} was already waited for: not signalling", self.what));
        assert!(pid > 0, "{}: pid {pid} would signal a group", self.what);
        // SAFETY: plain kill(2) on our own, not yet reaped, child's pid.
        unsafe { libc::kill(pid, signal) };
    }

    /// Waits for exit; a process still running when the watchdog expires is
    /// killed and the test fails with its log.
    pub fn wait(&mut self, scene: &Scene) -> ExitStatus {
        let child = self.child.as_mut().expect("not yet waited");
        let limit = scene.remaining();
        let start = Instant::now();
        loop {
            if let Some(status) = child.try_wait().expect("try_wait") {
                self.child = None;
                return status;
            }
            if start.elapsed() > limit {
                let _ = child.kill();
                let _ = child.wait();
                self.child = None;
                panic!("watchdog: {} did not exit\n{}", self.what, self.log_text());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn wait_success(&mut self, scene: &Scene) {
        let status = self.wait(scene);
        assert!(
            status.success(),
            "{} exited with {status}\n{}",
            self.what,
            self.log_text()
        );
    }

    pub fn log_text(&self) -> String {
        fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Blocks until the log contains `needle` (watchdog-bounded).
    pub fn wait_for_log(&self, scene: &Scene, needle: &str) {
        let start = Instant::now();
        while !self.log_text().contains(needle) {
            assert!(
                start.elapsed() < scene.remaining(),
                "watchdog: `{needle}` never appeared in the {} log\n{}",
                self.what,
                self.log_text()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(c) = &mut self.child {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// One received row of a peer's `.npy` record.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    pub sequence: u64,
    pub flags: u32,
    pub predictor: u8,
    pub values: [f64; 16],
}

pub fn read_rows(path: &Path) -> Vec<Row> {
    let bytes = fs::read(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let npy = npyz::NpyFile::new(&bytes[..]).expect("npy header");
    let shape = npy.shape().to_vec();
    assert_eq!(shape.len(), 2, "{}: 2-D expected", path.display());
    let cols = shape[1] as usize;
    assert_eq!(cols, 21);
    let data: Vec<f64> = npy.into_vec().expect("npy data");
    data.chunks(cols)
        .map(|r| {
            let mut values = [0.0; 16];
            values.copy_from_slice(&r[5..21]);
            Row {
                sequence: r[0] as u64,
                flags: r[1] as u32,
                predictor: r[2] as u8,
                values,
            }
        })
        .collect()
}

pub const REAL: u32 = 1;
pub const PREDICTED: u32 = 2;

/// One message of an MCAP recording.
#[derive(Debug, Clone)]
pub struct Message {
    pub topic: String,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// Reads every message of an MCAP file in file order. With `truncated`,
/// a file cut short by a crash is read up to its last complete chunk.
pub fn read_mcap(path: &Path, truncated: bool) -> Vec<Message> {
    let bytes = fs::read(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let options = if truncated {
        mcap::read::Options::IgnoreEndMagic.into()
    } else {
        Default::default()
    };
    let stream = mcap::MessageStream::new_with_options(&bytes, options).expect("mcap header");
    let mut out = Vec::new();
    for m in stream {
        match m {
            Ok(m) => out.push(Message {
                topic: m.channel.topic.clone(),
                log_time: m.log_time,
                data: m.data.to_vec(),
            }),
            Err(e) if truncated => {
                eprintln!(
                    "{}: stops after {} messages: {e}",
                    path.display(),
                    out.len()
                );
                break;
            }
            Err(e) => panic!("{}: {e}", path.display()),
        }
    }
    out
}

/// The last `/stats` snapshot of a recording.
pub fn last_stats(messages: &[Message]) -> tactile_gatewayd::StatsSnapshot {
    let m = messages
        .iter()
        .rev()
        .find(|m| m.topic == "/stats")
        .expect("a /stats message");
    serde_json::from_slice(&m.data).expect("stats JSON")
}

pub fn samples(messages: &[Message], topic: &str) -> Vec<tactile_signal::Sample> {
    messages
        .iter()
        .filter(|m| m.topic == topic)
        .map(|m| tactile_signal::Sample::from_le_bytes(&m.data).expect("sample bytes"))
        .collect()
}

/// Whether a publish-subscribe service of that name exists (a gateway has
/// opened its ports).
pub fn pubsub_exists(name: &str) -> bool {
    use iceoryx2::prelude::*;
    let service = ServiceName::new(name).expect("service name");
    ipc::Service::does_exist(
        &service,
        Config::global_config(),
        MessagingPattern::PublishSubscribe,
    )
    .expect("service lookup")
}
