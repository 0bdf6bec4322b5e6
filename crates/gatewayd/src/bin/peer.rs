//! `peer`: plays the operator or the robot against a running gatewayd.
//!
//! Exit codes: 0 done (or interrupted by SIGINT/SIGTERM after writing its
//! record); 1 runtime failure; 2 invalid command line or configuration.

#![forbid(unsafe_code)]

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use tactile_gatewayd::{Config, PeerOptions, TraceSource, run_peer};
use tactile_signal::Side;
use tactile_sim::{DelayConfig, Impairment, ImpairmentConfig, JitterConfig, LossConfig, Task};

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
    /// Seed of the impairment.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// What to replay: `sim` (the simulator on --task), `sim:<task>`, or a
    /// trace file (an IoTactileSim `sDB.txt` or its directory, a `.npy`
    /// array (n, 9), or delimited text with a header). A file is cycled.
    #[arg(long, default_value = "sim")]
    trace: String,
    /// The simulator's task for `--trace sim` (e.g. TappingMaxStiffnessZ).
    #[arg(long, default_value = "TappingMaxStiffnessZ")]
    task: String,
    /// Seed of the simulator (give both peers the same one: the two sides
    /// of one simulation belong together).
    #[arg(long, default_value_t = 0)]
    trace_seed: u64,
    /// The impairment as a TOML file in the signal crate's format
    /// (`[loss] model = "gilbert-elliott" ...`); replaces the flags below.
    #[arg(long, value_name = "FILE")]
    impairment: Option<PathBuf>,
    /// Bernoulli loss probability (the good state's, when bursts are on).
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
    /// Standard deviation of the normal jitter around the delay, µs (the
    /// delay is truncated at zero).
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
    /// Offset of this peer's clock from the gateway host's, ms: added to
    /// every sample's source time (a sender at another site).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    clock_offset_ms: i64,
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
            eprintln!("peer: {}", tactile_gatewayd::describe(e.as_ref()));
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
            eprintln!("peer: {}", tactile_gatewayd::describe(e.as_ref()));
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
    let impairment = impairment(cli)?;
    let task = Task::from_name(&cli.task).with_context(|| {
        let known: Vec<&str> = Task::ALL.iter().map(|t| t.folder()).collect();
        format!(
            "--task: unknown task `{}` (known: {})",
            cli.task,
            known.join(", ")
        )
    })?;
    let trace = TraceSource::parse(&cli.trace, task, cli.trace_seed)
        .map_err(|e| anyhow::anyhow!("--trace: {e}"))?;
    anyhow::ensure!(
        cli.malformed_every != Some(0),
        "--malformed-every: must be at least 1"
    );
    anyhow::ensure!(
        cli.duplicate_every != Some(0),
        "--duplicate-every: must be at least 1"
    );
    Ok(PeerOptions {
        schema: config.direction(side).params.schema.clone(),
        services: config.services.clone(),
        node_name: cli
            .node_name
            .clone()
            .unwrap_or_else(|| format!("tactile-peer-{}", side.name())),
        samples: cli.samples,
        start_sequence: cli.start_sequence,
        period: Duration::from_nanos(config.direction(side).params.stream.period_ns),
        trace,
        impairment,
        impairment_seed: cli.seed,
        clean_start: cli.clean_start,
        malformed_every: cli.malformed_every,
        duplicate_every: cli.duplicate_every,
        linger: Duration::from_millis(cli.linger_ms),
        wait_for_peers: cli.wait_for_peers_s.map(Duration::from_secs_f64),
        record: cli.record.clone(),
        record_sent: cli.record_sent.clone(),
        clock_offset_ns: cli
            .clock_offset_ms
            .checked_mul(1_000_000)
            .context("--clock-offset-ms: out of range")?,
    })
}

/// The impairment from `--impairment FILE`, or built from the flags:
/// Bernoulli loss, with `--burst-start` > 0 a Gilbert–Elliott chain whose
/// good state loses with `--loss` and whose bad state (mean length
/// `--burst-length`) loses everything; delay plus normal jitter.
fn impairment(cli: &Cli) -> Result<Impairment> {
    if let Some(path) = &cli.impairment {
        let config = ImpairmentConfig::from_toml_path(path)?;
        return config
            .validate()
            .with_context(|| format!("--impairment {}", path.display()));
    }
    anyhow::ensure!(
        cli.burst_length >= 1.0,
        "--burst-length: must be at least 1, got {}",
        cli.burst_length
    );
    let loss = if cli.burst_start > 0.0 {
        LossConfig::GilbertElliott {
            p_good_to_bad: cli.burst_start,
            p_bad_to_good: 1.0 / cli.burst_length,
            loss_in_good: cli.loss,
            loss_in_bad: 1.0,
        }
    } else if cli.loss > 0.0 {
        LossConfig::Bernoulli {
            probability: cli.loss,
        }
    } else {
        LossConfig::None
    };
    let jitter = if cli.jitter_us > 0.0 {
        JitterConfig::Normal {
            std_ms: cli.jitter_us * 1e-3,
        }
    } else {
        JitterConfig::None
    };
    let config = ImpairmentConfig {
        loss,
        delay: DelayConfig {
            base_ms: cli.delay_us * 1e-3,
            jitter,
        },
        ..ImpairmentConfig::default()
    };
    // The signal crate names the TOML field; say which flag set it.
    config.validate().map_err(|e| {
        anyhow::anyhow!("{e} (set by --loss/--burst-start/--burst-length/--delay-us/--jitter-us)")
    })
}
