//! `peer`: plays the operator or the robot against a running gatewayd.
//!
//! Exit codes: 0 done (or interrupted by SIGINT/SIGTERM after writing its
//! record); 1 runtime failure; 2 invalid command line or configuration.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use tactile_gatewayd::{Config, PeerOptions, run_peer};
use tactile_signal::Side;

/// Replays one side's trace at its real rate into the gateway through a
/// network impairment, and records what the gateway forwards of the other side.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// The gateway configuration (service names, sample period).
    #[arg(long, value_name = "FILE")]
    config: PathBuf,
    /// `operator` or `robot`.
    #[arg(long)]
    side: String,
    /// Samples to send.
    #[arg(long, default_value_t = 10_000)]
    samples: u64,
    /// Sequence number of the first sample.
    #[arg(long, default_value_t = 0)]
    start_sequence: u64,
    /// Seed of the simulated trace and of the impairment.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Bernoulli loss probability.
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    /// Probability per sample of entering a loss burst.
    #[arg(long, default_value_t = 0.0)]
    burst_start: f64,
    /// Mean burst length, samples.
    #[arg(long, default_value_t = 10.0)]
    burst_length: f64,
    /// Constant delay, µs.
    #[arg(long, default_value_t = 0.0)]
    delay_us: f64,
    /// Uniform extra delay, µs.
    #[arg(long, default_value_t = 0.0)]
    jitter_us: f64,
    /// Samples sent unimpaired at the start.
    #[arg(long, default_value_t = 20)]
    clean_start: u64,
    /// Send every k-th sample malformed (a NaN value).
    #[arg(long)]
    malformed_every: Option<u64>,
    /// Send every k-th sample twice.
    #[arg(long)]
    duplicate_every: Option<u64>,
    /// Keep receiving this long after the last send.
    #[arg(long, default_value_t = 500)]
    linger_ms: u64,
    /// Wait at most this long for the gateway and the other peer before sending.
    #[arg(long)]
    wait_for_peers_s: Option<f64>,
    /// Write the received samples to this .npy file.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Write the generated samples (before impairment) to this .npy file.
    #[arg(long)]
    record_sent: Option<PathBuf>,
    /// iceoryx2 node name (default: `tactile-peer-SIDE`).
    #[arg(long)]
    node_name: Option<String>,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .init();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let options = match options(&cli) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("peer: {e:#}");
            return ExitCode::from(2);
        }
    };
    match run_peer(&options).context("peer failed") {
        Ok(report) => {
            println!(
                "peer {}: generated {} sent {} impaired {} malformed {} | received {} ({} predicted){}",
                cli.side,
                report.generated,
                report.sent,
                report.impaired,
                report.malformed,
                report.received,
                report.received_predicted,
                if report.interrupted {
                    " | interrupted"
                } else {
                    ""
                }
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("peer: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn options(cli: &Cli) -> Result<PeerOptions> {
    let config = Config::load(&cli.config)?;
    let side = match cli.side.as_str() {
        "operator" => Side::Operator,
        "robot" => Side::Robot,
        other => anyhow::bail!("--side: expected `operator` or `robot`, got `{other}`"),
    };
    for (name, p) in [("--loss", cli.loss), ("--burst-start", cli.burst_start)] {
        anyhow::ensure!(
            (0.0..=1.0).contains(&p),
            "{name}: must lie in [0, 1], got {p}"
        );
    }
    anyhow::ensure!(
        cli.burst_length >= 1.0,
        "--burst-length: must be at least 1, got {}",
        cli.burst_length
    );
    anyhow::ensure!(
        cli.delay_us >= 0.0 && cli.jitter_us >= 0.0,
        "--delay-us and --jitter-us must be non-negative"
    );
    anyhow::ensure!(
        cli.malformed_every != Some(0),
        "--malformed-every: must be at least 1"
    );
    anyhow::ensure!(
        cli.duplicate_every != Some(0),
        "--duplicate-every: must be at least 1"
    );
    Ok(PeerOptions {
        side,
        services: config.services.clone(),
        node_name: cli
            .node_name
            .clone()
            .unwrap_or_else(|| format!("tactile-peer-{}", side.name())),
        samples: cli.samples,
        start_sequence: cli.start_sequence,
        period: Duration::from_nanos(config.direction(side).params.period_ns),
        trace_seed: cli.seed,
        impairment: tactile_gatewayd::interim::Impairment {
            loss: cli.loss,
            burst_start: cli.burst_start,
            burst_length: cli.burst_length,
            delay_us: cli.delay_us,
            jitter_us: cli.jitter_us,
            clean_start: cli.clean_start,
            seed: cli.seed,
        },
        malformed_every: cli.malformed_every,
        duplicate_every: cli.duplicate_every,
        linger: Duration::from_millis(cli.linger_ms),
        wait_for_peers: cli.wait_for_peers_s.map(Duration::from_secs_f64),
        record: cli.record.clone(),
        record_sent: cli.record_sent.clone(),
    })
}
