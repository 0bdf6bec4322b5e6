//! Writes the paper's seven tasks, simulated, to a folder: one sub-folder per
//! task holding the operator (`…Client.csv`) and robot (`…Server.csv`) sides in
//! the paper's Client/Server CSV format, plus the configuration used.
//!
//! ```text
//! cargo run -p tactile-sim --example simulate -- --out DIR [--seconds S] [--seed N] [--config sim.toml]
//! ```

use std::fs;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Parser;
use tactile_sim::{PaperCsvOptions, SimConfig, Task, simulate, write_jittered_client_server};

/// Simulate the seven teleoperation tasks and write them as Client/Server CSV pairs.
#[derive(Debug, Parser)]
struct Args {
    /// Folder to write into (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Duration of each task, seconds.
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    seconds: f64,
    /// Seed of every random draw; task `k` uses `seed + k`.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Simulator configuration (TOML); defaults when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Server clock minus client clock, µs, added to the Server time stamps
    /// (the paper's two sides run on independent clocks).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    server_clock_offset_us: i64,
    /// Standard deviation of the time-stamp jitter written to both files, µs.
    #[arg(long, default_value_t = 0.0)]
    timestamp_jitter_us: f64,
}

fn main() {
    if let Err(e) = run(Args::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!("--seconds must be a positive number, got {}", args.seconds);
    }
    let config = match &args.config {
        Some(path) => SimConfig::from_toml_path(path)?,
        None => SimConfig::default(),
    };
    fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let used = toml::to_string(&config).context("serialising the configuration")?;
    let header = format!(
        "# tactile-sim simulate: seconds = {}, seed = {} (task k uses seed + k), \
         server clock offset = {} us, time-stamp jitter = {} us\n",
        args.seconds, args.seed, args.server_clock_offset_us, args.timestamp_jitter_us
    );
    fs::write(args.out.join("sim.toml"), header + &used)
        .with_context(|| format!("writing {}", args.out.join("sim.toml").display()))?;

    for (k, task) in Task::ALL.into_iter().enumerate() {
        let seed = args.seed.wrapping_add(k as u64);
        let sim = simulate(task, &config, args.seconds, seed)
            .with_context(|| format!("simulating {task}"))?;
        let dir = args.out.join(task.folder());
        fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let client = dir.join(format!("{}Client.csv", task.folder()));
        let server = dir.join(format!("{}Server.csv", task.folder()));
        let options = PaperCsvOptions {
            server_clock_offset_us: args.server_clock_offset_us,
            jitter_sd_us: args.timestamp_jitter_us,
            seed,
        };
        write_jittered_client_server(&sim.pair, &client, &server, &options)
            .with_context(|| format!("writing {task}"))?;
        let contact = sim.truth.touch.iter().filter(|t| t.any()).count();
        println!(
            "{:34} {} samples, robot in contact {:5.1} %, seed {seed} -> {}",
            task.title(),
            sim.len(),
            100.0 * contact as f64 / sim.len() as f64,
            dir.display()
        );
    }
    Ok(())
}
