//! The gateway benches' harness: a bench config, a forwarder thread (the
//! gateway in-process, or a plain relay), and a client that times round
//! trips through it.

#![allow(dead_code)]

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use tactile_gatewayd::{
    Config, Control, Gateway, SampleReceiver, SampleSender, Summary, monotonic_ns,
};
use tactile_signal::{Sample, Schema, Side};

/// The bench gateway's config; `predictor(side)` is the body of that
/// side's `[*.predictor]` table and `extra` goes into `[gateway]`.
pub fn config_with(
    prefix: &str,
    wait: &str,
    predictor: impl Fn(&str) -> String,
    extra: &str,
) -> Config {
    parse(&config_text(prefix, wait, predictor, extra))
}

pub fn parse(text: &str) -> Config {
    Config::parse(text, std::path::Path::new("bench.toml")).expect("bench config")
}

/// The text behind [`config_with`].
pub fn config_text(
    prefix: &str,
    wait: &str,
    predictor: impl Fn(&str) -> String,
    extra: &str,
) -> String {
    // Both sides' tables differ only in their predictor.
    let side = |name: &str| {
        format!(
            "[{name}.predictor]\n{}\n[{name}.safety]\nmax-predictions = 2000\nrecover-samples = 1\n\
             variance-limit = 1e9\nforce-ramp-ms = 100\nrelease-ramp-ms = 1\nposition-limit = 10.0\n\
             velocity-limit = 100.0\nforce-limit = 20.0\nposition-step = 20.0\n\
             velocity-step = 200.0\nforce-step = 40.0\n",
            predictor(name)
        )
    };
    let (operator, robot) = (side("operator"), side("robot"));
    format!(
        r#"
[gateway]
node-name = "{prefix}-gw"
sample-period-us = 1000
deadline-slack-us = 500
stream-timeout-ms = 5000
wait = "{wait}"
{extra}
[services]
operator-in = "{prefix}/operator/in"
operator-out = "{prefix}/operator/out"
robot-in = "{prefix}/robot/in"
robot-out = "{prefix}/robot/out"
stats = "{prefix}/stats"
{operator}{robot}[metrics]
stats-interval-ms = 1000
log-interval-s = 3600
"#
    )
}

pub fn config(prefix: &str, wait: &str) -> Config {
    config_with(prefix, wait, linear, "")
}

const LINEAR: &str = "kind = \"chain\"\nmembers = [{ kind = \"linear\" }]";

/// Linear extrapolation alone, for either side.
pub fn linear(_side: &str) -> String {
    LINEAR.to_owned()
}

/// The chain member running the shipped ResNet bundle of `side`.
pub fn resnet_member(side: &str) -> String {
    let dir =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../models/{side}-resnet"));
    format!(
        "{{ kind = \"onnx\", bundle = {:?} }}",
        dir.display().to_string()
    )
}

/// The shipped ResNet bundle of `side` in front of linear extrapolation, as
/// in edge.toml.
pub fn bundle_predictor(side: &str) -> String {
    format!(
        "kind = \"chain\"\nmembers = [{}, {{ kind = \"linear\" }}]",
        resnet_member(side)
    )
}

/// A forwarder thread: the gateway, or a relay that republishes as is.
pub struct Forwarder {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<Option<Summary>>>,
}

impl Forwarder {
    pub fn gateway(config: Config) -> Forwarder {
        let control = Control::new();
        let stop = control.stop_flag();
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            let mut gw = Gateway::start(&config).expect("gateway");
            ready_tx.send(()).expect("ready");
            let reason = gw.run(&control, &mut |_| {}).expect("run");
            Some(gw.finish(reason).expect("finish"))
        });
        ready_rx.recv().expect("gateway started");
        Forwarder {
            stop,
            thread: Some(thread),
        }
    }

    pub fn relay(prefix: &str, spin: bool) -> Forwarder {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let (flag, prefix) = (stop.clone(), prefix.to_owned());
        let thread = std::thread::spawn(move || {
            let (node, _, _) =
                tactile_gatewayd::create_node(&format!("{prefix}-relay")).expect("node");
            let rx =
                SampleReceiver::open(&node, &format!("{prefix}/relay/in"), 1024, 1).expect("rx");
            let tx =
                SampleSender::open(&node, &format!("{prefix}/relay/out"), 1024, 1).expect("tx");
            let waitset = WaitSetBuilder::new()
                .create::<ipc::Service>()
                .expect("waitset");
            let _guard = waitset.attach_notification(rx.listener()).expect("attach");
            ready_tx.send(()).expect("ready");
            while !flag.load(Ordering::Relaxed) {
                if !spin {
                    let _ = waitset.wait_and_process_once_with_timeout(
                        |_| CallbackProgression::Continue,
                        Duration::from_millis(50),
                    );
                    rx.drain_events();
                }
                while let Some(s) = rx.receive().expect("receive") {
                    tx.send(&s).expect("send");
                }
            }
            None
        });
        ready_rx.recv().expect("relay started");
        Forwarder {
            stop,
            thread: Some(thread),
        }
    }

    pub fn finish(mut self) -> Option<Summary> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().and_then(|t| t.join().ok()).flatten()
    }
}

pub struct Client {
    pub tx: SampleSender,
    pub rx: SampleReceiver,
    sequence: AtomicU64,
    values: Vec<f64>,
}

impl Client {
    pub fn new(node: &Node<ipc::Service>, input: &str, output: &str) -> Client {
        Client {
            tx: SampleSender::open(node, input, 1024, 1).expect("tx"),
            rx: SampleReceiver::open(node, output, 1024, 1).expect("rx"),
            sequence: AtomicU64::new(0),
            values: vec![0.01; Schema::paper_default(Side::Operator).len()],
        }
    }

    /// Sends fresh samples until one comes back: a forwarder that has just
    /// started may not be connected yet, and a sample sent before that is
    /// never answered (resending the same sequence would be a duplicate).
    pub fn connect(&self) {
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        while std::time::Instant::now() < deadline {
            let seq = self.sequence.fetch_add(1, Ordering::Relaxed);
            let sample =
                Sample::real(Side::Operator, seq, monotonic_ns(), &self.values).expect("sample");
            self.tx.send(&sample).expect("send");
            let wait_until = std::time::Instant::now() + Duration::from_millis(5);
            while std::time::Instant::now() < wait_until {
                if let Some(s) = self.rx.receive().expect("receive")
                    && s.sequence == seq
                {
                    return;
                }
                std::hint::spin_loop();
            }
        }
        panic!("the forwarder did not answer within 10 s");
    }

    /// Connects, then runs `WARM_ROUND_TRIPS` unmeasured round trips (the
    /// gateway's session starts with its first sample).
    pub fn warm(&self) {
        self.connect();
        for _ in 0..WARM_ROUND_TRIPS {
            self.round_trip();
        }
    }

    /// One round trip, ns.
    pub fn round_trip(&self) -> u64 {
        let seq = self.sequence.fetch_add(1, Ordering::Relaxed);
        let sample =
            Sample::real(Side::Operator, seq, monotonic_ns(), &self.values).expect("sample");
        let t0 = monotonic_ns();
        self.tx.send(&sample).expect("send");
        loop {
            if let Some(s) = self.rx.receive().expect("receive")
                && s.sequence == seq
            {
                return monotonic_ns() - t0;
            }
            std::hint::spin_loop();
        }
    }
}

pub fn percentiles(label: &str, h: &Histogram<u64>) -> (f64, f64) {
    let (p50, p99) = (
        h.value_at_quantile(0.5) as f64 / 1e3,
        h.value_at_quantile(0.99) as f64 / 1e3,
    );
    println!(
        "{label}: p50 {p50:.2} us  p99 {p99:.2} us  (n = {})",
        h.len()
    );
    (p50, p99)
}

pub const ROUND_TRIPS: usize = 20_000;
pub const WARM_ROUND_TRIPS: usize = 2_000;

pub fn record_round_trips(client: &Client, h: &mut Histogram<u64>, n: usize) {
    for _ in 0..n {
        h.record(client.round_trip()).expect("record");
    }
}
