//! gatewayd under a service manager: systemd's notification protocol
//! (`Type=notify`, `deploy/gatewayd.service`) spoken to a socket the test
//! binds where systemd's would be, and the JSON log format.

mod harness;

use std::os::unix::net::UnixDatagram;
use std::path::Path;
use std::time::{Duration, Instant};

use harness::Scene;

/// Every notification datagram until `until` is among them (or the timeout).
fn read_until(socket: &UnixDatagram, seen: &mut Vec<String>, until: &str) {
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut buf = [0u8; 4096];
    while !seen.iter().any(|m| m.lines().any(|l| l == until)) {
        assert!(Instant::now() < deadline, "no {until} in {seen:?}");
        if let Ok(n) = socket.recv(&mut buf) {
            seen.push(String::from_utf8_lossy(&buf[..n]).into_owned());
        }
    }
}

#[test]
fn readiness_watchdog_reload_and_stop_are_notified_and_logs_are_json() {
    let scene = Scene::new("systemd");
    let config = scene.config("event", &[]);
    let path = scene.dir.join("notify.sock");
    let socket = UnixDatagram::bind(&path).expect("notify socket");
    socket
        .set_read_timeout(Some(Duration::from_millis(100)))
        .expect("timeout");
    // A 200 ms watchdog: pings every 100 ms from the forwarding loop.
    let mut gw = scene.gateway_with(
        &config,
        &["--log-format", "json"],
        &[
            ("NOTIFY_SOCKET", &path),
            ("WATCHDOG_USEC", Path::new("200000")),
        ],
    );
    let mut seen = Vec::new();
    read_until(&socket, &mut seen, "READY=1");
    // Pings keep coming while the loop runs: about ten in a second.
    let start = Instant::now();
    let mut pings = 0;
    let mut buf = [0u8; 4096];
    while start.elapsed() < Duration::from_secs(1) {
        if let Ok(n) = socket.recv(&mut buf) {
            pings += usize::from(String::from_utf8_lossy(&buf[..n]).trim() == "WATCHDOG=1");
        }
    }
    assert!(pings >= 3, "{pings} watchdog pings in a second");

    gw.signal(libc::SIGHUP);
    let mut reload = Vec::new();
    read_until(&socket, &mut reload, "RELOADING=1");
    let reloading = reload
        .iter()
        .find(|m| m.lines().any(|l| l == "RELOADING=1"))
        .expect("reloading");
    assert!(
        reloading.lines().any(|l| l.starts_with("MONOTONIC_USEC=")),
        "systemd refuses RELOADING=1 without MONOTONIC_USEC: {reloading:?}"
    );
    read_until(&socket, &mut reload, "READY=1");

    gw.signal(libc::SIGTERM);
    let mut stop = Vec::new();
    read_until(&socket, &mut stop, "STOPPING=1");
    gw.wait_success(&scene);

    // Every log line is one JSON object.
    let log = gw.log_text();
    let json_lines: Vec<&str> = log.lines().filter(|l| l.starts_with('{')).collect();
    assert!(json_lines.len() >= 3, "{log}");
    for line in &json_lines {
        let v: serde_json::Value = serde_json::from_str(line).expect("a JSON log line");
        assert!(v["level"].is_string() && v["fields"].is_object(), "{line}");
    }
    assert!(log.contains("SIGHUP: rebuilding predictors"));
}

#[test]
fn the_shipped_unit_file_verifies() {
    // systemd-analyze checks every directive; the binary path is pointed at
    // the one under test so that only the unit itself is judged.
    let unit = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../deploy/gatewayd.service"
    ))
    .expect("deploy/gatewayd.service");
    for needed in [
        "Type=notify",
        "WatchdogSec=",
        "ExecReload=/bin/kill -HUP $MAINPID",
        "NoNewPrivileges=yes",
    ] {
        assert!(unit.contains(needed), "{needed} missing");
    }
    let scene = Scene::new("unit");
    let path = scene.dir.join("gatewayd.service");
    std::fs::write(
        &path,
        unit.replace("/usr/local/bin/gatewayd", harness::GATEWAYD),
    )
    .expect("write");
    let out = match std::process::Command::new("systemd-analyze")
        .arg("verify")
        .arg(&path)
        .output()
    {
        Ok(out) => out,
        Err(e) => {
            eprintln!("skipped: systemd-analyze is not available ({e})");
            return;
        }
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && stderr.trim().is_empty(),
        "systemd-analyze verify: {stderr}"
    );
}

/// `Cpus_allowed_list` of a task of `pid`.
fn cpus_of(pid: i32, tid: &str) -> String {
    let status =
        std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .map(|v| v.trim().to_owned())
        .unwrap_or_default()
}

#[test]
fn the_forwarding_thread_gets_its_cpu_and_priority_or_says_why_not() {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cpus < 2 {
        eprintln!("skipped: one CPU, nothing to separate");
        return;
    }
    let scene = Scene::new("realtime");
    let base = std::fs::read_to_string(scene.config("event", &[])).expect("config");
    let text = base.replacen(
        "[gateway]\n",
        "[gateway]\nforwarding-cpus = [1]\nworker-cpus = [0]\nrealtime-priority = 10\nlock-memory = true\n",
        1,
    );
    let config = scene.dir.join("realtime.toml");
    std::fs::write(&config, text).expect("write");
    let mut gw = scene.gateway(&config);
    gw.wait_for_log(&scene, "gatewayd running");
    let pid = gw.pid().expect("running");
    // The main thread runs the forwarding loop; every other thread is a worker.
    let deadline = Instant::now() + Duration::from_secs(30);
    while cpus_of(pid, &pid.to_string()) != "1" {
        assert!(
            Instant::now() < deadline,
            "forwarding thread on {}",
            cpus_of(pid, &pid.to_string())
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let tasks: Vec<String> = std::fs::read_dir(format!("/proc/{pid}/task"))
        .expect("tasks")
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|t| *t != pid.to_string())
        .collect();
    assert!(!tasks.is_empty());
    for t in &tasks {
        assert_eq!(cpus_of(pid, t), "0", "worker thread {t}");
    }
    // SCHED_FIFO and locked memory where permitted, a warning where not
    // (set just after the affinity: wait for them).
    let policy = || -> u32 {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        stat.rsplit(')')
            .next()
            .and_then(|rest| rest.split_whitespace().nth(38))
            .and_then(|p| p.parse().ok())
            .unwrap_or(0)
    };
    let locked = || -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
        status
            .lines()
            .find_map(|l| l.strip_prefix("VmLck:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .unwrap_or(0)
    };
    while !((policy() == 1 || gw.log_text().contains("SCHED_FIFO priority 10"))
        && (locked() > 0 || gw.log_text().contains("cannot lock")))
    {
        assert!(
            Instant::now() < deadline,
            "policy {}, VmLck {} kB, log: {}",
            policy(),
            locked(),
            gw.log_text()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    gw.signal(libc::SIGTERM);
    gw.wait_success(&scene);
}

#[test]
fn a_notify_socket_that_is_gone_is_a_warning_not_a_failure() {
    let scene = Scene::new("notify-gone");
    let config = scene.config("event", &[]);
    let gone = scene.dir.join("no-such-dir/notify.sock");
    let mut gw = scene.gateway_with(
        &config,
        &[],
        &[
            ("NOTIFY_SOCKET", &gone),
            ("WATCHDOG_USEC", Path::new("100000")),
        ],
    );
    gw.wait_for_log(&scene, "cannot notify the service manager");
    gw.wait_for_log(&scene, "gatewayd running");
    // Pinging every 50 ms for a second: warned about a handful of times, not 20.
    std::thread::sleep(Duration::from_secs(1));
    let warnings = gw
        .log_text()
        .matches("cannot notify the service manager")
        .count();
    assert!(warnings <= 6, "{warnings} warnings");
    gw.signal(libc::SIGTERM);
    gw.wait_success(&scene);
}
