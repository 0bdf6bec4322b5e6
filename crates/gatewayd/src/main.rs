//! `gatewayd`: the tactile edge gateway.
//!
//! Exit codes: 0 clean shutdown (or a valid `--check-config`); 1 runtime
//! failure (iceoryx2, recording, predictors, a demo peer failed); 2 invalid
//! command line or configuration.

// One unsafe call, marked where it is: the environment is written before
// any thread exists.
#![deny(unsafe_code)]

use std::path::PathBuf;
use std::process::{Child, Command, ExitCode};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use tactile_gatewayd::{Config, Control, ExitReason, Gateway, StatsSnapshot, Summary, describe};
use tactile_signal::Side;

/// The tactile edge gateway: forwards operator commands and robot force
/// feedback over iceoryx2, substituting predictions for late or lost samples.
///
/// Exit codes: 0 clean shutdown or valid config; 1 runtime failure;
/// 2 invalid command line or configuration.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None, after_help = EXIT_CODES)]
struct Cli {
    /// The gateway configuration (see the commented edge.toml).
    #[arg(long, value_name = "FILE")]
    config: PathBuf,
    /// Validate the configuration, build the predictors, print a summary and exit.
    #[arg(long)]
    check_config: bool,
    /// Print a Foxglove layout for this configuration's recordings (a plot
    /// per channel of each side, the online error, the events) and exit.
    #[arg(long, conflicts_with_all = ["check_config", "demo"])]
    foxglove_layout: bool,
    /// Also spawn simulated operator and robot peers (the demo), stop after
    /// the configured duration and print a summary.
    #[arg(long)]
    demo: bool,
    /// Override the demo's duration, in seconds.
    #[arg(long, value_name = "SECONDS", requires = "demo")]
    demo_duration: Option<f64>,
    /// Log lines as human-readable text or as one JSON object per line (for
    /// journald or a log shipper); the level comes from RUST_LOG (default info).
    #[arg(long, value_enum, default_value_t = LogFormat::Text)]
    log_format: LogFormat,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum LogFormat {
    Text,
    Json,
}

const EXIT_CODES: &str = "Exit codes:
  0  clean shutdown (SIGINT, SIGTERM, the demo's end), or --check-config found the configuration valid
  1  runtime failure: iceoryx2, the recording (with recording.on-failure = \"exit\"), a demo peer
  2  invalid command line or configuration, a predictor or bundle that cannot be built included

Signals: SIGTERM and SIGINT stop (the output ends in the safe state); SIGHUP rebuilds the
predictors (bundles re-read from disk) without interrupting the streams.";

const EXIT_RUNTIME: u8 = 1;
const EXIT_CONFIG: u8 = 2;

fn main() -> ExitCode {
    // SAFETY: the first statement of main; no other thread exists yet.
    #[allow(unsafe_code)]
    unsafe {
        tactile_gatewayd::ask_for_one_zenoh_worker()
    };
    let zenoh_runtime = tactile_gatewayd::check_zenoh_runtime();
    let cli = Cli::try_parse();
    let log = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr);
    match cli.as_ref().map(|c| c.log_format) {
        Ok(LogFormat::Json) => log.json().init(),
        _ => log
            .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
            .init(),
    }
    let cli = match cli {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(EXIT_CONFIG)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let config = match Config::load(&cli.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("gatewayd: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    if let (Some(_), Err(e)) = (&config.link, &zenoh_runtime) {
        eprintln!("gatewayd: {e}");
        return ExitCode::from(EXIT_CONFIG);
    }
    if cli.check_config {
        return check_config(&config);
    }
    if cli.foxglove_layout {
        let layout = tactile_gatewayd::foxglove_layout(&config);
        println!(
            "{}",
            serde_json::to_string_pretty(&layout).unwrap_or_default()
        );
        return ExitCode::SUCCESS;
    }
    match run(&cli, &config) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gatewayd: {}", describe(e.as_ref()));
            ExitCode::from(EXIT_RUNTIME)
        }
    }
}

/// Prints the configuration for people and builds both predictors as a
/// start would (bundles loaded and their golden outputs replayed); a
/// predictor that cannot be built makes the configuration invalid.
fn check_config(config: &Config) -> ExitCode {
    let mut leads = Vec::new();
    for (_, direction) in config.directions() {
        match tactile_gatewayd::build(direction) {
            Ok(predictor) => leads.push(predictor.id().label()),
            Err(e) => {
                eprintln!(
                    "gatewayd: config {}: {}",
                    config.source.display(),
                    describe(&e)
                );
                return ExitCode::from(EXIT_CONFIG);
            }
        }
    }
    print!("{}", config.summary());
    println!(
        "predictors built: operator -> robot starts with {}, robot -> operator with {}",
        leads[0], leads[1]
    );
    ExitCode::SUCCESS
}

fn run(cli: &Cli, config: &Config) -> Result<()> {
    let control = Control::new();
    control.install_sighup()?;
    let mut gateway = Gateway::start(config).context("starting the gateway")?;
    tracing::info!(config = %config.source.display(), wait = ?config.wait, "gatewayd running");
    if let Some(addr) = gateway.prometheus_addr() {
        tracing::info!("prometheus metrics on http://{addr}/metrics");
    }
    let summary = if cli.demo {
        let duration = cli
            .demo_duration
            .map(Duration::from_secs_f64)
            .unwrap_or(config.demo.duration);
        run_demo(config, gateway, &control, duration)?
    } else {
        let reason = gateway.run(&control, &mut |_| {})?;
        gateway.finish(reason)?
    };
    print_summary(config, &summary);
    Ok(())
}

struct Peers(Vec<(String, Child)>);

impl Drop for Peers {
    fn drop(&mut self) {
        for (_, child) in &mut self.0 {
            if let Ok(None) = child.try_wait() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

fn run_demo(
    config: &Config,
    mut gateway: Gateway,
    control: &Control,
    duration: Duration,
) -> Result<Summary> {
    let exe = std::env::current_exe().context("locating gatewayd")?;
    let peer = exe.with_file_name("peer");
    anyhow::ensure!(
        peer.is_file(),
        "the demo needs the peer binary next to gatewayd ({}); build it with `cargo build -p tactile-gatewayd --bins`",
        peer.display()
    );
    let d = &config.demo;
    let samples =
        (duration.as_secs_f64() * 1e9 / config.operator.params.stream.period_ns as f64) as u64;
    let mut peers = Peers(Vec::new());
    // With a link, the other side's peer runs at the other site, started
    // there by that site's `gatewayd --demo`: wait longer for it.
    let local: Vec<(&str, u64)> = [("operator", d.seed), ("robot", d.seed + 1)]
        .into_iter()
        .filter(|(side, _)| {
            config
                .link
                .as_ref()
                .is_none_or(|l| l.remote.name() != *side)
        })
        .collect();
    let wait_s = if config.link.is_some() { "120" } else { "10" };
    for (side, seed) in local {
        let child = Command::new(&peer)
            .args([
                "--config",
                &config.source.display().to_string(),
                "--side",
                side,
            ])
            .args([
                "--samples",
                &samples.to_string(),
                "--seed",
                &seed.to_string(),
            ])
            // One simulation, both its sides: the same trace seed for both peers.
            // A trace file (the real one holds the operator side only)
            // drives the operator; the robot then plays the simulator.
            .args([
                "--trace",
                if side == "operator" || d.trace.starts_with("sim") {
                    &d.trace
                } else {
                    "sim"
                },
                "--trace-seed",
                &d.seed.to_string(),
            ])
            .args([
                "--loss",
                &d.loss.to_string(),
                "--burst-start",
                &d.burst_start.to_string(),
            ])
            .args(["--burst-length", &d.burst_length.to_string()])
            .args([
                "--delay-us",
                &d.delay_us.to_string(),
                "--jitter-us",
                &d.jitter_us.to_string(),
            ])
            .args(["--wait-for-peers-s", wait_s, "--linger-ms", "300"])
            .spawn()
            .with_context(|| format!("spawning the {side} peer"))?;
        peers.0.push((side.to_owned(), child));
    }
    let who: Vec<&str> = peers.0.iter().map(|(side, _)| side.as_str()).collect();
    println!(
        "demo: gateway + {} peer(s) for {:.0} s (Ctrl-C to stop early)",
        who.join(" and "),
        duration.as_secs_f64()
    );
    let started = Instant::now();
    let limit = duration + Duration::from_secs(if config.link.is_some() { 122 } else { 12 });
    let mut peers_done = false;
    let mut on_stats = |s: &StatsSnapshot| {
        print_live(config, s);
        if !peers_done
            && peers
                .0
                .iter_mut()
                .all(|(_, c)| matches!(c.try_wait(), Ok(Some(_))))
        {
            peers_done = true;
        }
        if peers_done || started.elapsed() > limit {
            control.request_stop();
        }
    };
    let reason = gateway.run(control, &mut on_stats)?;
    let mut failures = Vec::new();
    for (side, child) in &mut peers.0 {
        if reason == ExitReason::Signal {
            let _ = child.wait();
            continue;
        }
        match child.try_wait() {
            Ok(Some(status)) if status.success() => {}
            Ok(Some(status)) => failures.push(format!("{side} peer exited with {status}")),
            _ => failures.push(format!("{side} peer did not finish in time")),
        }
    }
    // The summary must be written even when a peer failed.
    let summary = gateway.finish(reason)?;
    if !failures.is_empty() {
        print_summary(config, &summary);
        anyhow::bail!("{}", failures.join("; "));
    }
    Ok(summary)
}

/// Whether this site reports a direction: not one it relays to the other
/// site, which predicts it and reports it there.
fn reported(config: &Config, d: &tactile_gatewayd::DirectionStats) -> bool {
    [Side::Operator, Side::Robot]
        .into_iter()
        .find(|side| side.name() == d.side)
        .is_none_or(|side| !config.relayed_over_link(side))
}

fn print_live(config: &Config, s: &StatsSnapshot) {
    for d in s.directions.iter().filter(|d| reported(config, d)) {
        println!("[{:6.1} s] {}", s.uptime_ns as f64 / 1e9, d.summary_line());
    }
}

fn print_summary(config: &Config, summary: &Summary) {
    println!("gatewayd stopped ({:?})", summary.reason);
    for d in summary
        .stats
        .directions
        .iter()
        .filter(|d| reported(config, d))
    {
        println!("  {}", d.summary_line());
        for c in &d.channels {
            if let (Some(acc), Some(rmse), Some(hold)) = (c.acc_range, c.rmse, c.hold_rmse) {
                println!(
                    "    {:>4}: acc_range {:5.1}%  rmse {:.3e}  hold {:.3e}  ({} scored)",
                    c.name,
                    100.0 * acc,
                    rmse,
                    hold,
                    c.scored
                );
            }
        }
    }
    let link = &summary.stats.gateway.link;
    if *link != tactile_gatewayd::LinkCounters::default() {
        println!("  {}", link.summary_line());
    }
    for r in &summary.recordings {
        println!("  recording: {}", r.display());
    }
    if summary.records_dropped > 0 {
        println!("  recorder dropped {} records", summary.records_dropped);
    }
}
