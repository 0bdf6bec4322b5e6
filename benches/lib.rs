//! Criterion benches for tactile; see the `benches/` targets. This library
//! holds what several benches share.
//!
//! [`ThreadCpuTime`] is a criterion measurement of the benchmark thread's
//! CPU time. On a shared, oversubscribed machine wall time mostly measures
//! the scheduler; CPU time measures the code. Benches report both.
//!
//! [`LatencyRecord`] keeps the percentile passes' figures as JSON next to
//! criterion's own output, so that `tactile report` can put the measured
//! inference times into its table instead of copying them by hand.

use std::path::PathBuf;
use std::time::Duration;

use criterion::Throughput;
use criterion::measurement::{Measurement, ValueFormatter};

/// A criterion measurement: the CPU time consumed by the calling thread.
#[derive(Debug)]
pub struct ThreadCpuTime;

/// CPU time consumed by the calling thread so far (`CLOCK_THREAD_CPUTIME_ID`).
pub fn thread_cpu_time() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec and the clock id is a
    // constant the kernel supports on every Linux this project targets.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

impl Measurement for ThreadCpuTime {
    type Intermediate = Duration;
    type Value = Duration;

    fn start(&self) -> Duration {
        thread_cpu_time()
    }
    fn end(&self, start: Duration) -> Duration {
        thread_cpu_time().saturating_sub(start)
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, value: &Duration) -> f64 {
        value.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuNanos
    }
}

/// Formats nanoseconds of CPU time like criterion formats wall time.
#[derive(Debug)]
pub struct CpuNanos;

impl ValueFormatter for CpuNanos {
    fn scale_values(&self, typical: f64, values: &mut [f64]) -> &'static str {
        let (factor, unit) = match typical {
            t if t < 1e3 => (1.0, "ns (cpu)"),
            t if t < 1e6 => (1e-3, "us (cpu)"),
            t if t < 1e9 => (1e-6, "ms (cpu)"),
            _ => (1e-9, "s (cpu)"),
        };
        values.iter_mut().for_each(|v| *v *= factor);
        unit
    }

    fn scale_throughputs(
        &self,
        _: f64,
        throughput: &Throughput,
        values: &mut [f64],
    ) -> &'static str {
        let per = match *throughput {
            Throughput::Elements(n) | Throughput::ElementsAndBytes { elements: n, .. } => n,
            Throughput::Bytes(n) | Throughput::BytesDecimal(n) | Throughput::Bits(n) => n,
        } as f64;
        values.iter_mut().for_each(|v| *v = per * 1e9 / *v);
        "elem/s (cpu)"
    }

    fn scale_for_machines(&self, _: &mut [f64]) -> &'static str {
        "ns"
    }
}

/// Where [`LatencyRecord::write`] puts `<name>.json`: `$TACTILE_LATENCY_DIR`,
/// else `tactile-latency/` in the cargo target directory
/// (`$CARGO_TARGET_DIR`, else the workspace's `target/`).
pub fn latency_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("TACTILE_LATENCY_DIR") {
        return PathBuf::from(dir);
    }
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target"));
    target.join("tactile-latency")
}

/// Percentiles of one measured operation, in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percentiles {
    /// Calls measured.
    pub calls: u64,
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Largest.
    pub max: u64,
}

/// Latency figures of one bench run: `(subject, operation, clock) -> percentiles`,
/// written as one JSON document with the time and the machine it ran on.
#[derive(Debug, Default)]
pub struct LatencyRecord {
    rows: Vec<serde_json::Value>,
}

impl LatencyRecord {
    /// Adds the figures of `operation` on `subject` (e.g. `fc`, `prepare`)
    /// measured with `clock` (`wall` or `thread_cpu`).
    pub fn add(&mut self, subject: &str, operation: &str, clock: &str, p: Percentiles) {
        self.rows.push(serde_json::json!({
            "subject": subject,
            "operation": operation,
            "clock": clock,
            "calls": p.calls,
            "p50_ns": p.p50,
            "p99_ns": p.p99,
            "p999_ns": p.p999,
            "max_ns": p.max,
        }));
    }

    /// Writes `<latency_dir>/<name>.json`; a failure is reported, not fatal
    /// (the figures were printed already).
    pub fn write(&self, name: &str) {
        let dir = latency_dir();
        let path = dir.join(format!("{name}.json"));
        let unix = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let doc = serde_json::json!({
            "format": "tactile.latency.v1",
            "bench": name,
            "unix_time": unix,
            "machine": machine(),
            "unit": "ns",
            "rows": self.rows,
        });
        let written = std::fs::create_dir_all(&dir).and_then(|()| {
            std::fs::write(
                &path,
                serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n",
            )
        });
        match written {
            Ok(()) => println!("latency figures written to {}", path.display()),
            Err(e) => eprintln!("could not write {}: {e}", path.display()),
        }
    }
}

/// The CPU model (from `/proc/cpuinfo`, "unknown CPU" where unreadable) and core count.
fn machine() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = info
        .lines()
        .find_map(|l| {
            l.strip_prefix("model name")
                .and_then(|r| r.split(':').nth(1))
        })
        .map(str::trim)
        .unwrap_or("unknown CPU");
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{model}, {cores} cores")
}

/// Pins the calling thread to CPU `cpu`; whether the kernel accepted it (a
/// CPU the machine lacks, or a cpuset without it, is refused).
pub fn pin_current_thread_to(cpu: usize) -> bool {
    if cpu >= libc::CPU_SETSIZE as usize {
        return false;
    }
    // SAFETY: `set` is a zeroed cpu_set_t on the stack, CPU_SET writes
    // within it (`cpu` is below CPU_SETSIZE), and sched_setaffinity reads
    // `size_of::<cpu_set_t>()` bytes from it for the calling thread (0).
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    }
}
