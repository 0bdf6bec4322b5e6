//! Writes the paper's seven tasks, simulated, to a folder: one sub-folder per
//! task holding the operator (`…Client.csv`) and robot (`…Server.csv`) sides in
//! the paper's Client/Server CSV format, plus the configuration used.
//!
//! ```text
//! cargo run -p tactile-signal --example simulate -- --out DIR [--seconds S] [--seed N] [--config sim.toml]
//! ```

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Parser;
use tactile_signal::{SIM_CHANNELS, SimConfig, Simulation, Task, simulate};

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
        "# tactile-signal simulate: seconds = {}, seed = {} (task k uses seed + k)\n",
        args.seconds, args.seed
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
        write_side(&client, &sim, &sim.pair.operator.data, "PacketRate")?;
        write_side(&server, &sim, &sim.pair.robot.data, "ForcePacketRate")?;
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

// Interim writer (signal-sim): replaced by signal-core's Client/Server CSV
// writer once it lands. Column 0 is the timestamp in microseconds, then
// P x,y,z, V x,y,z, F x,y,z, then the packet rate (packets per second).
fn write_side(path: &Path, sim: &Simulation, rows: &[f64], rate_column: &str) -> Result<()> {
    let file = fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = BufWriter::new(file);
    writeln!(w, "Timestamp,PX,PY,PZ,VX,VY,VZ,FX,FY,FZ,{rate_column}")?;
    let period_us = 1e6 / sim.config.rate_hz;
    for (i, row) in rows.chunks_exact(SIM_CHANNELS).enumerate() {
        write!(w, "{}", (i as f64 * period_us).round() as u64)?;
        for v in row {
            write!(w, ",{v}")?;
        }
        writeln!(w, ",{}", sim.config.rate_hz)?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
