//! The jittered Client/Server writer: stamps reproducible from the seed,
//! bounded, of the requested spread, and read back onto the right grid.

use std::path::Path;

use tactile_signal::{
    ClientServerOptions, ClockAlignment, Schema, Side, Trace, TracePair, read_client_server,
    write_client_server,
};
use tactile_sim::{PaperCsvOptions, SimError, StampJitter, write_jittered_client_server};

fn ramp(side: Side, n: usize) -> Trace {
    let data = (0..n * 9).map(|k| k as f64 * 1e-3).collect();
    Trace::new(Schema::paper_default(side), 1000.0, 0, data).unwrap()
}

fn pair(n: usize) -> TracePair {
    TracePair::new(ramp(Side::Operator, n), ramp(Side::Robot, n)).unwrap()
}

/// The integer µs stamps in column 0 of a written paper CSV file.
fn stamps(path: &Path) -> Vec<i64> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|line| line.split(',').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn jittered_stamps_are_bounded_reproducible_and_of_the_requested_spread() {
    let dir = tempfile::tempdir().unwrap();
    let n = 20_000;
    let sd_us = 40.0;
    let options = PaperCsvOptions {
        server_clock_offset_us: 1_500,
        jitter_sd_us: sd_us,
        seed: 3,
    };
    let path = |name: &str| dir.path().join(name);
    write_jittered_client_server(&pair(n), path("c1.csv"), path("s1.csv"), &options).unwrap();
    write_jittered_client_server(&pair(n), path("c2.csv"), path("s2.csv"), &options).unwrap();
    assert_eq!(stamps(&path("c1.csv")), stamps(&path("c2.csv")));
    assert_eq!(stamps(&path("s1.csv")), stamps(&path("s2.csv")));

    for (file, offset_us) in [("c1.csv", 0), ("s1.csv", options.server_clock_offset_us)] {
        let noise: Vec<f64> = stamps(&path(file))
            .iter()
            .enumerate()
            .map(|(i, &s)| (s - offset_us - 1_000 * i as i64) as f64)
            .collect();
        // Clipped to ±0.45 periods, then rounded to whole µs.
        assert!(noise.iter().all(|e| e.abs() <= 450.0), "{file}");
        // The clip at > 11 sd is never reached, so the spread is the normal
        // one: the sample variance's standard error is sd² √(2 / n); rounding
        // adds 1/12 µs².
        let var = noise.iter().map(|e| e * e).sum::<f64>() / n as f64;
        let want = sd_us * sd_us + 1.0 / 12.0;
        let se = sd_us * sd_us * (2.0 / n as f64).sqrt();
        assert!((var - want).abs() < 5.0 * se, "{file}: variance {var}");
    }
    // The two files draw from different seeds.
    let client: Vec<i64> = stamps(&path("c1.csv"));
    let server: Vec<i64> = stamps(&path("s1.csv"))
        .iter()
        .map(|s| s - options.server_clock_offset_us)
        .collect();
    assert_ne!(client, server);
}

#[test]
fn no_jitter_writes_the_exact_stamps_of_the_plain_writer() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name);
    let p = pair(500);
    for jitter_sd_us in [0.0, -1.0] {
        let options = PaperCsvOptions {
            server_clock_offset_us: -250,
            jitter_sd_us,
            seed: 9,
        };
        write_jittered_client_server(&p, path("c.csv"), path("s.csv"), &options).unwrap();
        write_client_server(&p, path("c0.csv"), path("s0.csv"), -250).unwrap();
        for (a, b) in [("c.csv", "c0.csv"), ("s.csv", "s0.csv")] {
            assert_eq!(
                std::fs::read(path(a)).unwrap(),
                std::fs::read(path(b)).unwrap()
            );
        }
    }
}

#[test]
fn jittered_files_read_back_onto_the_client_grid() {
    let dir = tempfile::tempdir().unwrap();
    let (client, server) = (dir.path().join("c.csv"), dir.path().join("s.csv"));
    let offset_us = 2_000_000;
    let options = PaperCsvOptions {
        server_clock_offset_us: offset_us,
        jitter_sd_us: 40.0,
        seed: 5,
    };
    let p = pair(3_000);
    write_jittered_client_server(&p, &client, &server, &options).unwrap();
    let read = ClientServerOptions {
        alignment: ClockAlignment::ServerOffsetUs(offset_us as f64),
        ..ClientServerOptions::default()
    };
    let back = read_client_server(&client, &server, &read).unwrap();
    // The overlap loses at most the first and last sample to the jitter.
    assert!((back.len() as i64 - 3_000).abs() <= 2, "{}", back.len());
    assert!(
        back.operator.t0_ns.abs() <= 450_000,
        "{}",
        back.operator.t0_ns
    );
}

#[test]
fn a_non_finite_jitter_is_refused_by_name() {
    for sd in [f64::NAN, f64::INFINITY] {
        assert!(matches!(
            StampJitter::new(sd, 0),
            Err(SimError::InvalidParameter {
                field: "jitter-sd-us",
                ..
            })
        ));
    }
    let dir = tempfile::tempdir().unwrap();
    let options = PaperCsvOptions {
        jitter_sd_us: f64::NAN,
        ..PaperCsvOptions::default()
    };
    let err = write_jittered_client_server(
        &pair(10),
        dir.path().join("c.csv"),
        dir.path().join("s.csv"),
        &options,
    )
    .unwrap_err();
    assert!(err.to_string().contains("jitter-sd-us"), "{err}");
}
