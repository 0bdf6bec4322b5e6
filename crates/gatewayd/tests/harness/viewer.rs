//! The Node.js readers of tools/viewer-check (the libraries Foxglove itself
//! reads recordings and live views with), run on what a test made.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use serde_json::Value;

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The checker `script`, or `None` (with a message) where Node.js or its
/// packages are missing; under CI=true they are required.
pub fn viewer_check(script: &str) -> Option<PathBuf> {
    let dir = repo().join("tools/viewer-check");
    let node = Command::new("node").arg("--version").output();
    if node.is_ok_and(|o| o.status.success()) && dir.join("node_modules").is_dir() {
        return Some(dir.join(script));
    }
    let why = format!(
        "needs node and {}/node_modules (make node-deps)",
        dir.display()
    );
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{why}");
    eprintln!("skipping: {why}");
    None
}

/// Starts a checker, its output piped ([`run_check`], [`LiveCheck`]).
fn spawn_check(script: &Path, args: &[&str], env: &[(&str, &str)]) -> Child {
    Command::new("node")
        .arg(script)
        .args(args)
        .envs(env.iter().copied())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run node")
}

/// A live view's client (check-live.mjs, check-browser.mjs) running
/// beside the test, started once it has subscribed.
pub struct LiveCheck {
    child: Child,
    stderr: std::thread::JoinHandle<String>,
}

/// How long a client may take to start and subscribe: Node.js or Chromium
/// starting on a loaded machine.
const SUBSCRIBE_WITHIN: std::time::Duration = std::time::Duration::from_secs(60);

impl LiveCheck {
    /// Starts `script` and waits until it prints `subscribed` on standard
    /// error, so that a stream started next is seen whole.
    pub fn start(script: &Path, args: &[&str], env: &[(&str, &str)]) -> LiveCheck {
        use std::io::BufRead;
        let mut child = spawn_check(script, args, env);
        let stderr = child.stderr.take().expect("piped stderr");
        let (tx, rx) = std::sync::mpsc::channel();
        let stderr = std::thread::spawn(move || {
            let mut text = String::new();
            for line in std::io::BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                if line == "subscribed" {
                    let _ = tx.send(());
                }
                text.push_str(&line);
                text.push('\n');
            }
            text
        });
        if rx.recv_timeout(SUBSCRIBE_WITHIN).is_err() {
            let _ = child.kill();
            let out = child.wait_with_output().expect("checker");
            panic!(
                "{} did not subscribe within {SUBSCRIBE_WITHIN:?}: {}\n{}",
                script.display(),
                String::from_utf8_lossy(&out.stdout),
                stderr.join().unwrap_or_default()
            );
        }
        LiveCheck { child, stderr }
    }

    /// Waits for the client to finish: its exit status and its JSON report.
    pub fn report(self) -> (bool, Value) {
        let out = self.child.wait_with_output().expect("node");
        let stderr = self.stderr.join().unwrap_or_default();
        parse_report(&out, &stderr)
    }
}

/// The report a checker printed, or a panic with what it said instead.
fn parse_report(out: &std::process::Output, stderr: &str) -> (bool, Value) {
    let report = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "no report ({e}): {}\n{stderr}",
            String::from_utf8_lossy(&out.stdout),
        )
    });
    (out.status.success(), report)
}

/// Runs a checker: its exit status and its JSON report.
pub fn run_check(script: &Path, args: &[&str]) -> (bool, Value) {
    report(spawn_check(script, args, &[]))
}

/// Waits for a checker: its exit status and its JSON report.
pub fn report(child: Child) -> (bool, Value) {
    let out = child.wait_with_output().expect("node");
    parse_report(&out, &String::from_utf8_lossy(&out.stderr))
}

/// A viewer that subscribes to every channel of the live view at `addr`
/// and then never reads: the slow client a server must not wait for.
pub fn stalled_viewer(addr: &str) -> tungstenite::WebSocket<std::net::TcpStream> {
    use tungstenite::Message;
    use tungstenite::client::IntoClientRequest;
    let stream = std::net::TcpStream::connect(addr).expect("connect");
    let mut request = format!("ws://{addr}")
        .into_client_request()
        .expect("request");
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.sdk.v1".parse().expect("header"),
    );
    let (mut socket, _) = tungstenite::client(request, stream).expect("handshake");
    loop {
        if let Message::Text(text) = socket.read().expect("read") {
            let message: Value = serde_json::from_str(&text).expect("json");
            if message["op"] == "advertise" {
                let subscriptions: Vec<Value> = message["channels"]
                    .as_array()
                    .expect("channels")
                    .iter()
                    .enumerate()
                    .map(|(id, c)| serde_json::json!({"id": id, "channelId": c["id"]}))
                    .collect();
                let subscribe =
                    serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
                socket
                    .send(Message::Text(subscribe.to_string().into()))
                    .expect("subscribe");
                return socket;
            }
        }
    }
}
