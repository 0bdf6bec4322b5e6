//! What a SIGHUP reload costs the forwarding thread, in isolation.
//!
//! The gateway builds the new chain on a reload thread and feeds it the
//! direction's recent outputs there ([`Direction::replay`],
//! [`Replay::feed`]); the forwarding thread only swaps it in at a sample
//! boundary ([`Direction::swap_predictor`]), feeding it the few outputs
//! published while it was being built. This drives the shipped `edge.toml`
//! operator direction (its chain: the ResNet bundle, the online GP, the
//! hold) in-process on the real trace at 1 ms with 10 % loss, and reloads
//! it `RELOADS` times: each reload builds and feeds the chain as the reload
//! thread does (timed, not on the forwarding thread), lets the samples that
//! arrive meanwhile through, runs the gateway's catch-up rounds (the
//! outputs published meanwhile fed on the reload thread too, until at most
//! `SWAP_CATCH_UP` are left), and times the swap. For comparison it also
//! times, in the same run, the swap without the catch-up rounds and the
//! whole rebuild on the forwarding thread (build, feed, swap), which is what
//! a reload would stall forwarding by without the reload thread.
//!
//! `cargo run --release -p tactile-benches --example reload_swap [-- RELOADS]`
//! (from the repository root; reads `../shared/data/iotactilesim/sDB.txt`).

use std::path::Path;
use std::time::Instant;

use tactile_gatewayd::{Config, Direction, DirectionEvent, DirectionSink, SWAP_CATCH_UP, build};
use tactile_signal::{Sample, Side, read_iotactilesim};

const MS: u64 = 1_000_000;
const WARMUP: u64 = 6000;
/// The gateway's `MAX_CATCH_UP_ROUNDS` (crate-private there).
const MAX_ROUNDS: u32 = 4;

#[derive(Debug, Default)]
struct Count {
    published: u64,
}

impl DirectionSink for Count {
    fn publish(&mut self, s: &Sample) {
        self.published += 1;
        std::hint::black_box(s);
    }
    fn record_input(&mut self, _: u64, _: &Sample) {}
    fn record_output(&mut self, _: u64, _: &Sample) {}
    fn event(&mut self, _: u64, _: DirectionEvent) {}
}

/// Percentiles of `xs` (µs), sorted in place.
fn summary(xs: &mut [f64]) -> String {
    xs.sort_by(f64::total_cmp);
    let at = |q: f64| xs[((xs.len() - 1) as f64 * q).round() as usize];
    format!(
        "p50 {:9.1} µs   p99 {:9.1} µs   max {:9.1} µs",
        at(0.5),
        at(0.99),
        xs[xs.len() - 1]
    )
}

fn main() {
    let reloads: usize = std::env::args()
        .nth(1)
        .map_or(50, |n| n.parse().expect("RELOADS"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let config = Config::load(&root.join("edge.toml")).expect("edge.toml");
    let dir = &config.operator;
    let trace = read_iotactilesim(root.join("../shared/data/iotactilesim/sDB.txt")).expect("trace");
    let n = trace.channels();
    let mut d = Direction::new(dir.params.clone(), build(dir).expect("chain"));
    let mut sink = Count::default();
    let mut k = 0u64;
    // One sample period: every 10th sample lost, so the chain predicts as it would live.
    let step = |d: &mut Direction, sink: &mut Count, k: &mut u64| {
        let now = *k * MS;
        d.poll(now, sink);
        if *k % 10 != 9 {
            let row = trace.row((*k as usize) % trace.len());
            let s = Sample::real(Side::Operator, *k, now, &row[..n]).expect("sample");
            d.on_sample(now, &s, sink);
        }
        *k += 1;
    };
    while k < WARMUP {
        step(&mut d, &mut sink, &mut k);
    }
    let (mut off_thread, mut swap, mut no_rounds, mut inline) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut caught_up, mut rounds) = (0u64, 0u32);
    for _ in 0..reloads {
        // The reload thread: build and feed.
        let t0 = Instant::now();
        let replay = d.replay();
        let mut fresh = build(dir).expect("chain");
        replay.feed(fresh.as_mut());
        let mut built_us = t0.elapsed().as_secs_f64() * 1e6;
        // Forwarding goes on meanwhile: one sample per elapsed millisecond.
        let mut during = (built_us / 1000.0).ceil() as u64;
        for _ in 0..during {
            step(&mut d, &mut sink, &mut k);
        }
        // The gateway's catch-up rounds, also on the reload thread.
        let mut replay = replay;
        let mut round = 0;
        while round < MAX_ROUNDS && d.catch_up(&replay) > SWAP_CATCH_UP {
            let t = Instant::now();
            replay = d.replay_since(&replay);
            replay.feed(fresh.as_mut());
            let us = t.elapsed().as_secs_f64() * 1e6;
            built_us += us;
            // The samples that arrive while it is fed: at least the one that found it fed.
            during = ((us / 1000.0).ceil() as u64).max(1);
            for _ in 0..during {
                step(&mut d, &mut sink, &mut k);
            }
            round += 1;
        }
        rounds += round;
        off_thread.push(built_us);
        caught_up += d.catch_up(&replay);
        let t1 = Instant::now();
        let old = d.swap_predictor(fresh, &replay, k * MS, &mut sink);
        swap.push(t1.elapsed().as_secs_f64() * 1e6);
        drop(old);
        for _ in 0..200 {
            step(&mut d, &mut sink, &mut k);
        }
        // The same reload without catch-up rounds: the swap feeds all that
        // was published while the chain was built.
        let replay = d.replay();
        let t = Instant::now();
        let mut fresh = build(dir).expect("chain");
        replay.feed(fresh.as_mut());
        let during = (t.elapsed().as_secs_f64() * 1e3).ceil() as u64;
        for _ in 0..during {
            step(&mut d, &mut sink, &mut k);
        }
        let t1 = Instant::now();
        let old = d.swap_predictor(fresh, &replay, k * MS, &mut sink);
        no_rounds.push(t1.elapsed().as_secs_f64() * 1e6);
        drop(old);
        for _ in 0..200 {
            step(&mut d, &mut sink, &mut k);
        }
        // The same reload done on the forwarding thread from start to swap.
        let t2 = Instant::now();
        let replay = d.replay();
        let mut fresh = build(dir).expect("chain");
        replay.feed(fresh.as_mut());
        let old = d.swap_predictor(fresh, &replay, k * MS, &mut sink);
        inline.push(t2.elapsed().as_secs_f64() * 1e6);
        drop(old);
        for _ in 0..200 {
            step(&mut d, &mut sink, &mut k);
        }
    }
    println!(
        "{reloads} reloads of the shipped operator chain, {} samples, {} published",
        k, sink.published
    );
    println!(
        "reload thread (build + feed, {:.1} catch-up rounds on average): {}",
        f64::from(rounds) / reloads as f64,
        summary(&mut off_thread)
    );
    println!(
        "forwarding thread, swap ({:.0} outputs caught up on average): {}",
        caught_up as f64 / reloads as f64,
        summary(&mut swap)
    );
    println!(
        "forwarding thread, swap without catch-up rounds: {}",
        summary(&mut no_rounds)
    );
    println!(
        "all of it on the forwarding thread:     {}",
        summary(&mut inline)
    );
}
