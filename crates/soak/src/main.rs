//! The soak: `make soak DURATION=3600` (not part of CI).
//!
//! The release gatewayd with the shipped predictor chain (model bundle, online
//! GP, hold) and both directions at 1 kHz from two peers, through the
//! impairment model at 30 % loss in bursts, normal jitter well past the period
//! (so samples reorder), explicit reordering, duplicates and malformed
//! samples; every `--restart-every-s` one peer (alternately) is killed with
//! SIGKILL and a new one started on fresh sequence numbers, and every
//! `--reload-every-s` the gateway gets SIGHUP. At the end it checks what the
//! gateway recorded and what the peers received:
//!
//! - every sequence number of a session published exactly once, real or
//!   predicted, in order (the `/…/out` topics, and each surviving peer's
//!   record of what it received);
//! - no published value non-finite, outside its bound or further than its
//!   step from the previous output;
//! - the gateway's resident memory per slice, and its growth after the first;
//! - deadline -> substitute p50/p99 per slice (the interval quantiles of the
//!   recorded `/stats`, which the gateway publishes once per slice here).
//!
//! It writes `summary.md` in its directory and exits non-zero when a check
//! fails. Built and run by `make soak`; by hand:
//!
//! ```sh
//! cargo build --release --locked -p tactile-gatewayd -p tactile-soak --bins
//! target/release/soak --duration-s 3600
//! ```
//!
//! A crate of its own, not an example of gatewayd's: an example builds with
//! gatewayd's dev-dependencies, whose features would rebuild half the
//! release dependency tree that `make demo` already has.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail, ensure};
use clap::Parser;
use tactile_signal::{SampleFlags, SampleTopic, Side, read_recording};

/// Long-run check of gatewayd under faults.
#[derive(Debug, Parser)]
struct Cli {
    /// How long both streams run.
    #[arg(long, default_value_t = 3600)]
    duration_s: u64,
    /// Length of one reporting slice (RSS, substitution quantiles, a recording file).
    #[arg(long, default_value_t = 300)]
    slice_s: u64,
    /// Kill one peer (alternately) and start a new one this often.
    #[arg(long, default_value_t = 180)]
    restart_every_s: u64,
    /// Send the gateway SIGHUP this often.
    #[arg(long, default_value_t = 60)]
    reload_every_s: u64,
    /// Where the config, logs, recordings and summary go (default: `target/soak/<unix s>`).
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Only check the recordings of an earlier run in `--dir`.
    #[arg(long, requires = "dir")]
    check_only: bool,
}

/// The output envelope the soak configures (both sides, from edge.toml):
/// bound and largest step per channel kind, in schema order p, v, f.
const BOUND: [f64; 3] = [3.0, 20.0, 40.0];
const STEP: [f64; 3] = [0.05, 2.5, 4.0];
/// Sequence numbers a restarted peer skips, past `gateway.resync-gap`.
const RESTART_JUMP: u64 = 100_000;

fn main() -> Result<()> {
    let cli = Cli::parse();
    ensure!(
        cli.duration_s > 0 && cli.slice_s > 0,
        "durations must be positive"
    );
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()?;
    let bins = std::env::current_exe()?
        .parent()
        .context("locating target/<profile>")?
        .to_owned();
    let dir = cli.dir.clone().unwrap_or_else(|| {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        repo.join("target/soak").join(now.to_string())
    });
    if cli.check_only {
        let mut report = Report::default();
        check_recordings(&dir.join("recordings"), &mut report)?;
        print!("{}", report.checks());
        ensure!(
            report.failures.is_empty(),
            "soak failed: {}",
            report.failures.join("; ")
        );
        return Ok(());
    }
    fs::create_dir_all(&dir)?;
    let name = format!("soak{}", std::process::id());
    let config = write_config(&repo, &dir, &name, cli.slice_s)?;
    let impairment = dir.join("impairment.toml");
    fs::write(&impairment, IMPAIRMENT)?;

    let started = Instant::now();
    let mut gateway = Command::new(bins.join("gatewayd"))
        .arg("--config")
        .arg(&config)
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(fs::File::create(dir.join("gatewayd.log"))?)
        .spawn()
        .context("starting gatewayd (build it: make soak)")?;
    let total = cli.duration_s * 1000;
    let mut peers = [Side::Operator, Side::Robot].map(|side| PeerRun {
        side,
        generation: 0,
        start_sequence: 0,
        started: Instant::now(),
        child: None,
    });
    for p in &mut peers {
        p.spawn(&bins, &config, &impairment, &dir, total)?;
    }
    let mut rss = Vec::new();
    let mut kills = 0usize;
    let mut reloads = 0usize;
    let (mut next_slice, mut next_restart, mut next_reload) =
        (cli.slice_s, cli.restart_every_s, cli.reload_every_s);
    let end = Duration::from_secs(cli.duration_s);
    while started.elapsed() < end {
        std::thread::sleep(Duration::from_millis(200));
        let t = started.elapsed().as_secs();
        if let Some(status) = gateway.try_wait()? {
            bail!(
                "gatewayd exited early with {status} (log: {})",
                dir.join("gatewayd.log").display()
            );
        }
        if t >= next_slice {
            next_slice += cli.slice_s;
            rss.push((t, rss_kib(gateway.id())?));
        }
        if t >= next_reload {
            next_reload += cli.reload_every_s;
            signal(gateway.id(), libc::SIGHUP);
            reloads += 1;
        }
        if t >= next_restart && t + 30 < cli.duration_s {
            next_restart += cli.restart_every_s;
            let p = &mut peers[kills % 2];
            kills += 1;
            p.kill();
            let remaining = total.saturating_sub(started.elapsed().as_millis() as u64);
            p.spawn(&bins, &config, &impairment, &dir, remaining)?;
        }
    }
    // The surviving peers finish their samples (or are stopped) and write their records.
    for p in &mut peers {
        p.finish()?;
    }
    signal(gateway.id(), libc::SIGTERM);
    let status = gateway.wait()?;
    ensure!(status.success(), "gatewayd exited with {status}");
    let wall = started.elapsed();

    let mut report = Report::default();
    check_recordings(&dir.join("recordings"), &mut report)?;
    for p in &peers {
        check_received(&p.record_path(&dir), p.side.opposite(), &mut report)?;
    }
    let summary = report.summary(&cli, wall, kills, reloads, &rss);
    fs::write(dir.join("summary.md"), &summary)?;
    print!("{summary}");
    ensure!(
        report.failures.is_empty(),
        "soak failed: {}",
        report.failures.join("; ")
    );
    Ok(())
}

const IMPAIRMENT: &str = r#"# 30 % loss in bursts: bad state (all lost) one sample in six, mean burst
# 10 samples; the good state loses 16 % at random.
[loss]
model = "gilbert-elliott"
p-good-to-bad = 0.02
p-bad-to-good = 0.1
loss-in-good = 0.16
loss-in-bad = 1.0

# Jitter beyond the period reorders samples; some also overtake explicitly.
[delay]
base-ms = 0.1
[delay.jitter]
model = "normal"
std-ms = 1.2

[reorder]
probability = 0.01
extra-delay-ms = 3.0

[duplicate]
probability = 0.01
"#;

/// The shipped edge.toml with this soak's service names, directories, slice
/// and absolute bundle paths.
fn write_config(repo: &Path, dir: &Path, name: &str, slice_s: u64) -> Result<PathBuf> {
    let shipped = fs::read_to_string(repo.join("edge.toml"))?;
    let mut text = String::new();
    for line in shipped.lines() {
        let line = match line.split_once(" = ") {
            Some(("node-name", _)) => format!("node-name = \"{name}-gw\""),
            Some((key, value)) if value.starts_with("\"tactile/") => {
                format!("{key} = \"{name}/{}", &value[9..])
            }
            Some(("bundle", value)) => {
                format!("bundle = \"{}/{}", repo.display(), &value[1..])
            }
            Some(("directory", _)) => "directory = \"recordings\"".to_owned(),
            Some(("rotate-interval-s", _)) => format!("rotate-interval-s = {slice_s}"),
            Some(("stats-interval-ms", _)) => format!("stats-interval-ms = {}", slice_s * 1000),
            Some(("log-interval-s", _)) => format!("log-interval-s = {slice_s}"),
            _ => line.to_owned(),
        };
        text.push_str(&line);
        text.push('\n');
    }
    let path = dir.join("edge.toml");
    fs::write(&path, text)?;
    Ok(path)
}

struct PeerRun {
    side: Side,
    generation: u32,
    start_sequence: u64,
    started: Instant,
    child: Option<Child>,
}

impl PeerRun {
    fn record_path(&self, dir: &Path) -> PathBuf {
        dir.join(format!(
            "received-by-{}-{}.npy",
            self.side.name(),
            self.generation
        ))
    }

    fn spawn(
        &mut self,
        bins: &Path,
        config: &Path,
        impairment: &Path,
        dir: &Path,
        samples: u64,
    ) -> Result<()> {
        if self.child.is_some() {
            // A new peer: new sequence numbers, past the resync gap.
            self.generation += 1;
            self.start_sequence += self.started.elapsed().as_millis() as u64 + RESTART_JUMP;
        }
        self.started = Instant::now();
        let log = fs::File::create(dir.join(format!(
            "peer-{}-{}.log",
            self.side.name(),
            self.generation
        )))?;
        let child = Command::new(bins.join("peer"))
            .arg("--config")
            .arg(config)
            .args(["--side", self.side.name()])
            .args(["--samples", &samples.to_string()])
            .args(["--start-sequence", &self.start_sequence.to_string()])
            .args([
                "--seed",
                &(u64::from(self.generation) * 2 + self.side.as_u8() as u64).to_string(),
            ])
            .args(["--trace", "sim:TappingMaxStiffnessZ", "--trace-seed", "7"])
            .arg("--impairment")
            .arg(impairment)
            .args([
                "--malformed-every",
                "997",
                "--wait-for-peers-s",
                "60",
                "--linger-ms",
                "1000",
            ])
            .args([
                "--node-name",
                &format!("soak-{}-{}", self.side.name(), self.generation),
            ])
            .arg("--record")
            .arg(self.record_path(dir))
            .stdout(log.try_clone()?)
            .stderr(log)
            .spawn()?;
        self.child = Some(child);
        Ok(())
    }

    fn kill(&mut self) {
        if let Some(child) = &mut self.child {
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    fn finish(&mut self) -> Result<()> {
        let Some(child) = &mut self.child else {
            return Ok(());
        };
        let deadline = Instant::now() + Duration::from_secs(20);
        while child.try_wait()?.is_none() {
            if Instant::now() > deadline {
                signal(child.id(), libc::SIGTERM);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        Ok(())
    }
}

fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) on a child's pid; no memory is involved.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

fn rss_kib(pid: u32) -> Result<u64> {
    let status = fs::read_to_string(format!("/proc/{pid}/status"))?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches(" kB").trim().parse().ok())
        .context("VmRSS in /proc/<pid>/status")
}

#[derive(Default)]
struct Report {
    failures: Vec<String>,
    /// Per output topic: published, of them predicted, sessions seen.
    published: BTreeMap<&'static str, (u64, u64, u64)>,
    /// Per receiving peer record: rows, sessions.
    received: Vec<(String, u64, u64)>,
    /// (uptime s, side, substitutes, p50 µs, p99 µs) per recorded /stats.
    slices: Vec<(f64, String, u64, f64, f64)>,
    outside: u64,
    non_finite: u64,
    /// Per output topic: (log time, sequence) of every output, for the gaps.
    times: [Vec<(u64, u64)>; 2],
    /// Log times of the `predictor-reloaded` events (one per direction and reload).
    reloads: Vec<u64>,
}

/// Walks every recording file in order: each output topic's sequence numbers
/// strictly increase, by one inside a session; every value finite and within
/// the envelope of the previous output.
fn check_recordings(dir: &Path, report: &mut Report) -> Result<()> {
    let mut files: Vec<PathBuf> = fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    ensure!(!files.is_empty(), "no recording in {}", dir.display());
    let mut last: [Option<(u64, [f64; 16])>; 2] = [None, None];
    for file in &files {
        let rec = read_recording(file).with_context(|| file.display().to_string())?;
        for (i, side) in [Side::Operator, Side::Robot].into_iter().enumerate() {
            let topic = SampleTopic::new(side, false);
            let entry = report.published.entry(side.name()).or_default();
            for r in rec.samples(topic) {
                let s = &r.value;
                entry.0 += 1;
                entry.1 += u64::from(s.sample_flags().contains(SampleFlags::PREDICTED));
                match last[i] {
                    Some((q, _)) if s.sequence <= q => report.failures.push(format!(
                        "{}: sequence {} published after {q}",
                        topic.topic(),
                        s.sequence
                    )),
                    Some((q, _)) if s.sequence != q + 1 => entry.2 += 1,
                    None => entry.2 += 1,
                    _ => {}
                }
                for (c, v) in s.values().iter().enumerate() {
                    let kind = c / 3;
                    if !v.is_finite() {
                        report.non_finite += 1;
                    } else if v.abs() > BOUND[kind]
                        || last[i]
                            .is_some_and(|(_, p)| (v - p[c]).abs() > STEP[kind] * (1.0 + 1e-12))
                    {
                        report.outside += 1;
                    }
                }
                last[i] = Some((s.sequence, s.values));
                report.times[i].push((r.log_time_ns, s.sequence));
            }
        }
        for e in &rec.events {
            if e.value["event"] == "predictor-reloaded" {
                report.reloads.push(e.log_time_ns);
            }
        }
        for st in &rec.stats {
            let uptime = st.value["uptime_ns"].as_f64().unwrap_or(0.0) / 1e9;
            for d in st.value["directions"].as_array().into_iter().flatten() {
                report.slices.push((
                    uptime,
                    d["side"].as_str().unwrap_or("?").to_owned(),
                    d["interval_substitutions"].as_u64().unwrap_or(0),
                    d["interval_substitution_delay_p50_ns"]
                        .as_f64()
                        .unwrap_or(f64::NAN)
                        / 1e3,
                    d["interval_substitution_delay_p99_ns"]
                        .as_f64()
                        .unwrap_or(f64::NAN)
                        / 1e3,
                ));
            }
        }
    }
    if report.non_finite + report.outside > 0 {
        report.failures.push(format!(
            "{} non-finite and {} out-of-envelope output values",
            report.non_finite, report.outside
        ));
    }
    Ok(())
}

/// A peer's record of what the gateway forwarded to it: sequence numbers
/// strictly increasing, by one except where a new session of the other side
/// began.
fn check_received(path: &Path, stream: Side, report: &mut Report) -> Result<()> {
    let bytes = fs::read(path).with_context(|| path.display().to_string())?;
    let npy = npyz::NpyFile::new(&bytes[..])?;
    let rows: Vec<f64> = npy.into_vec()?;
    let (mut n, mut sessions, mut last) = (0u64, 0u64, None::<u64>);
    for row in rows.chunks_exact(21) {
        let seq = row[0] as u64;
        n += 1;
        match last {
            Some(q) if seq <= q => report.failures.push(format!(
                "{}: {} stream sequence {seq} received after {q}",
                path.display(),
                stream.name()
            )),
            Some(q) if seq != q + 1 => sessions += 1,
            None => sessions += 1,
            _ => {}
        }
        if row[5..].iter().any(|v| !v.is_finite()) {
            report
                .failures
                .push(format!("{}: a non-finite value at {seq}", path.display()));
        }
        last = Some(seq);
    }
    report
        .received
        .push((path.display().to_string(), n, sessions));
    Ok(())
}

/// Longest gap between consecutive outputs of one session (ms): within
/// 100 ms of a predictor swap, and elsewhere, with the p99 of all gaps.
fn forwarding_gaps(times: &[(u64, u64)], reloads: &[u64]) -> (f64, f64, f64) {
    const NEAR_NS: u64 = 100_000_000;
    let (mut near, mut far, mut all) = (0u64, 0u64, Vec::with_capacity(times.len()));
    for w in times.windows(2) {
        let ((t0, q0), (t1, q1)) = (w[0], w[1]);
        if q1 != q0 + 1 {
            continue; // a new session: the silence of a killed peer, not a stall
        }
        let gap = t1.saturating_sub(t0);
        all.push(gap);
        let i = reloads.partition_point(|&r| r + NEAR_NS < t0);
        if reloads.get(i).is_some_and(|&r| r <= t1 + NEAR_NS) {
            near = near.max(gap);
        } else {
            far = far.max(gap);
        }
    }
    all.sort_unstable();
    let p99 = all.get(all.len() * 99 / 100).copied().unwrap_or(0);
    (near as f64 / 1e6, far as f64 / 1e6, p99 as f64 / 1e6)
}

impl Report {
    /// The checks and figures that come from the recordings alone.
    fn checks(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "| output topic | published | predicted | sessions |\n| --- | ---: | ---: | ---: |"
        );
        for (topic, (n, p, sessions)) in &self.published {
            let _ = writeln!(s, "| /{topic}/out | {n} | {p} | {sessions} |");
        }
        let _ = writeln!(
            s,
            "\nNon-finite output values: {}; outside the envelope: {}.\n",
            self.non_finite, self.outside
        );
        let mut reloads = self.reloads.clone();
        reloads.sort_unstable();
        let _ = writeln!(
            s,
            "Forwarding gaps between consecutive outputs of a session, ms ({} predictor swaps):\n\n\
             | output topic | longest within 100 ms of a swap | longest elsewhere | p99 |\n\
             | --- | ---: | ---: | ---: |",
            reloads.len()
        );
        for (i, side) in ["operator", "robot"].into_iter().enumerate() {
            let (near, far, p99) = forwarding_gaps(&self.times[i], &reloads);
            let _ = writeln!(s, "| /{side}/out | {near:.2} | {far:.2} | {p99:.2} |");
        }
        let _ = writeln!(
            s,
            "\n| uptime s | side | substitutes | p50 µs | p99 µs |\n| ---: | --- | ---: | ---: | ---: |"
        );
        for (t, side, n, p50, p99) in &self.slices {
            let _ = writeln!(s, "| {t:.0} | {side} | {n} | {p50:.1} | {p99:.1} |");
        }
        let _ = writeln!(
            s,
            "\nChecks: {}",
            if self.failures.is_empty() {
                "all passed".to_owned()
            } else {
                self.failures.join("; ")
            }
        );
        s
    }

    fn summary(
        &self,
        cli: &Cli,
        wall: Duration,
        kills: usize,
        reloads: usize,
        rss: &[(u64, u64)],
    ) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# gatewayd soak: {} s at 1 kHz per direction\n",
            cli.duration_s
        );
        let _ = writeln!(
            s,
            "Wall {:.0} s; {kills} peer kills (SIGKILL, restarted on new sequence numbers), {reloads} SIGHUP reloads; \
             impairment: 30 % loss in bursts, jitter 1.2 ms, 1 % reordered, 1 % duplicated, every 997th sample malformed.\n",
            wall.as_secs_f64()
        );
        let _ = writeln!(
            s,
            "| receiver record | rows | sessions |\n| --- | ---: | ---: |"
        );
        for (path, n, sessions) in &self.received {
            let _ = writeln!(s, "| {path} | {n} | {sessions} |");
        }
        let _ = writeln!(s, "\n| t s | gatewayd RSS MiB |\n| ---: | ---: |");
        for (t, kib) in rss {
            let _ = writeln!(s, "| {t} | {:.1} |", *kib as f64 / 1024.0);
        }
        if let (Some(first), Some(last)) = (rss.first(), rss.last()) {
            let _ = writeln!(
                s,
                "\nRSS growth after the first slice: {:+.1} MiB.",
                (last.1 as f64 - first.1 as f64) / 1024.0
            );
        }
        let _ = writeln!(s);
        s.push_str(&self.checks());
        s
    }
}
