//! The live view's cost to the forwarding loop: pass-through of a gateway
//! serving `[live]` with a Foxglove viewer connected and without, against a
//! gateway without it, in the same run.

mod support;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use criterion::{Criterion, criterion_group};
use hdrhistogram::Histogram;
use support::*;

/// A Foxglove WebSocket client subscribed to every channel of a live view,
/// reading until dropped.
struct Viewer {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<u64>>,
}

impl Viewer {
    fn connect(port: u16) -> Viewer {
        use tungstenite::Message;
        use tungstenite::client::IntoClientRequest;
        let mut request = format!("ws://127.0.0.1:{port}")
            .into_client_request()
            .expect("request");
        request.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            "foxglove.sdk.v1".parse().expect("header"),
        );
        let (mut socket, _) = tungstenite::connect(request).expect("connect to the live view");
        let mut subscriptions = Vec::new();
        while subscriptions.len() < 6 {
            if let Message::Text(text) = socket.read().expect("read") {
                let message: serde_json::Value = serde_json::from_str(&text).expect("json");
                if message["op"] == "advertise" {
                    for channel in message["channels"].as_array().expect("channels") {
                        let id = subscriptions.len();
                        subscriptions
                            .push(serde_json::json!({"id": id, "channelId": channel["id"]}));
                    }
                }
            }
        }
        let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
        socket
            .send(Message::Text(subscribe.to_string().into()))
            .expect("subscribe");
        if let tungstenite::stream::MaybeTlsStream::Plain(stream) = socket.get_mut() {
            stream
                .set_read_timeout(Some(Duration::from_millis(50)))
                .expect("timeout");
        }
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut binary = 0;
            while !flag.load(Ordering::Relaxed) {
                if let Ok(Message::Binary(_)) = socket.read() {
                    binary += 1;
                }
            }
            binary
        });
        Viewer {
            stop,
            thread: Some(thread),
        }
    }

    /// Disconnects; the messages received.
    fn finish(mut self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().and_then(|t| t.join().ok()).unwrap_or(0)
    }
}

/// Pass-through of a gateway serving the live view (every sample topic at
/// the highest rate, 1 kHz) with a viewer connected and without, against a
/// gateway without the live view, single round trips interleaved in the
/// same run (event mode), the viewer connected in every other phase.
fn live_view(_c: &mut Criterion) {
    const PHASES: usize = 10;
    let prefix = format!("bench{}-live", std::process::id());
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("port")
        .port();
    let mut text = config_text(&format!("{prefix}-on"), "event", linear, "");
    text.push_str(&format!(
        "[live]\nlisten = \"127.0.0.1:{port}\"\nrate-hz = 1000\n"
    ));
    let with_live = Forwarder::gateway(parse(&text));
    let without = Forwarder::gateway(config(&format!("{prefix}-off"), "event"));
    let (node, _, _) = tactile_gatewayd::create_node(&format!("{prefix}-client")).expect("node");
    let client = |name: &str| {
        Client::new(
            &node,
            &format!("{prefix}-{name}/operator/in"),
            &format!("{prefix}-{name}/operator/out"),
        )
    };
    let (via_live, via_plain) = (client("on"), client("off"));
    via_live.warm();
    via_plain.warm();
    let hist = || Histogram::<u64>::new(3).expect("hist");
    let (mut watched, mut unwatched, mut plain) = (hist(), hist(), hist());
    let mut received = 0;
    for phase in 0..PHASES {
        let viewer = (phase % 2 == 1).then(|| Viewer::connect(port));
        let h = if viewer.is_some() {
            &mut watched
        } else {
            &mut unwatched
        };
        for _ in 0..ROUND_TRIPS / PHASES {
            record_round_trips(&via_live, h, 1);
            record_round_trips(&via_plain, &mut plain, 1);
        }
        received += viewer.map_or(0, Viewer::finish);
    }
    let (w50, w99) = percentiles("[event] live view, a viewer connected   ", &watched);
    let (u50, u99) = percentiles("[event] live view, no viewer            ", &unwatched);
    let (p50, p99) = percentiles("[event] no live view                    ", &plain);
    println!(
        "[event] a viewer adds: p50 {:.2} us  p99 {:.2} us; the live view itself: p50 {:.2} us  p99 {:.2} us; the viewer received {received} messages",
        w50 - u50,
        w99 - u99,
        u50 - p50,
        u99 - p99
    );
    with_live.finish();
    without.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = live_view
}

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
