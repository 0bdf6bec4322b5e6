//! Physical invariants of the bilateral teleoperation simulator.

use tactile_sim::{SimConfig, SimError, Simulation, Task, simulate};

const SECONDS: f64 = 12.0;

fn run(task: Task, config: &SimConfig, seed: u64) -> Simulation {
    simulate(task, config, SECONDS, seed).unwrap_or_else(|e| panic!("{task}: {e}"))
}

fn all_tasks(config: &SimConfig, seed: u64) -> Vec<Simulation> {
    Task::ALL.iter().map(|&t| run(t, config, seed)).collect()
}

/// The error and its sources, as `anyhow`'s `{:#}` prints them.
fn chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        out += &format!(": {s}");
        source = s.source();
    }
    out
}

fn xyz(row: &[f64], offset: usize) -> [f64; 3] {
    [row[offset], row[offset + 1], row[offset + 2]]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn norm(a: [f64; 3]) -> f64 {
    dist(a, [0.0; 3])
}

#[test]
fn there_is_no_contact_force_in_free_air() {
    let config = SimConfig::default();
    for sim in all_tasks(&config, 1) {
        let mut free = 0;
        for i in 0..sim.len() {
            if !sim.truth.touch[i].any() {
                free += 1;
                assert_eq!(sim.truth.contact_force[i], [0.0; 3], "{} row {i}", sim.task);
                assert_eq!(xyz(sim.robot_row(i), 6), [0.0; 3], "{} row {i}", sim.task);
            }
        }
        assert!(free > 0, "{} never leaves the surfaces", sim.task);
    }
    for task in [Task::HorizontalMovementFast, Task::HorizontalMovementSlow] {
        let sim = run(task, &config, 2);
        assert!(
            sim.truth.touch.iter().all(|t| !t.any()),
            "{task} touched a surface"
        );
        assert!((0..sim.len()).all(|i| xyz(sim.operator_row(i), 6) == [0.0; 3]));
    }
}

#[test]
fn contact_forces_point_out_of_the_surface() {
    let config = SimConfig::default();
    let sigma = config.sensor.noise_std_n;
    for sim in all_tasks(&config, 3) {
        let mut touching = 0;
        for i in 0..sim.len() {
            let touch = sim.truth.touch[i];
            let f = sim.truth.contact_force[i];
            let sensed = xyz(sim.robot_row(i), 6);
            // The floor's normal is +z, the wall's is -y. With one surface
            // touched, the other components are friction, tangential to it.
            if touch.floor && !touch.wall {
                touching += 1;
                assert!(f[2] >= 0.0, "{} row {i}: floor pulls {f:?}", sim.task);
                assert!(
                    sensed[2] >= -5.0 * sigma,
                    "{} row {i}: {sensed:?}",
                    sim.task
                );
            }
            if touch.wall && !touch.floor {
                touching += 1;
                assert!(f[1] <= 0.0, "{} row {i}: wall pulls {f:?}", sim.task);
                assert!(sensed[1] <= 5.0 * sigma, "{} row {i}: {sensed:?}", sim.task);
            }
        }
        let expects_contact = !matches!(
            sim.task,
            Task::HorizontalMovementFast | Task::HorizontalMovementSlow
        );
        assert_eq!(touching > 0, expects_contact, "{}", sim.task);
    }
}

#[test]
fn pressing_tasks_press_with_the_intended_force() {
    let config = SimConfig::default();
    for task in [Task::DragMaxStiffnessY, Task::TapAndHoldMaxStiffnessZSlow] {
        let sim = run(task, &config, 4);
        let forces: Vec<f64> = (0..sim.len())
            .filter(|&i| sim.truth.touch[i].any())
            .map(|i| norm(sim.truth.contact_force[i]))
            .collect();
        let share = forces.len() as f64 / sim.len() as f64;
        assert!(
            share > 0.3,
            "{task}: in contact only {share:.2} of the time"
        );
        let mut sorted = forces.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        // The operator aims for press-min-n..press-max-n at equilibrium.
        assert!(
            (config.hand.press_min_n * 0.5..=config.hand.press_max_n * 1.5).contains(&median),
            "{task}: median contact force {median:.2} N"
        );
    }
}

#[test]
fn dragging_friction_opposes_the_sliding_direction() {
    let config = SimConfig::default();
    let sim = run(Task::DragMaxStiffnessY, &config, 5);
    let mut sliding = 0;
    for i in 0..sim.len() {
        let t = sim.truth.touch[i];
        let vx = sim.robot_row(i)[3];
        let f = sim.truth.contact_force[i];
        // The normal force is zero while the surface's damper cancels the
        // spring (fast separation); friction needs a normal force.
        let pressed = f[1] < 0.0;
        if t.wall
            && !t.floor
            && pressed
            && vx.abs() > 10.0 * config.environment.stick_velocity_m_per_s
        {
            sliding += 1;
            assert!(f[0] * vx < 0.0, "row {i}: friction {} with v_x {vx}", f[0]);
            // Coulomb: |F_t| = μ F_n once sliding faster than the stick velocity.
            let ft = (f[0] * f[0] + f[2] * f[2]).sqrt();
            let mu = config.environment.friction_coefficient;
            assert!((ft - mu * f[1].abs()).abs() <= 1e-9 * (1.0 + ft), "row {i}");
        }
    }
    assert!(sliding > 1000, "only {sliding} sliding samples");
}

fn tracking_errors(sim: &Simulation, lag: usize) -> Vec<f64> {
    // Free air now and over the last 100 ms (contact transients excluded).
    (lag + 100..sim.len())
        .filter(|&i| (i - lag - 100..=i).all(|j| !sim.truth.touch[j].any()))
        .map(|i| dist(xyz(sim.robot_row(i), 0), xyz(sim.operator_row(i - lag), 0)))
        .collect()
}

#[test]
fn the_robot_tracks_the_delayed_operator_within_the_pd_bound() {
    for delay_ms in [0.0, 5.0, 20.0] {
        let config = SimConfig {
            delay_ms,
            ..SimConfig::default()
        };
        let lag = (delay_ms * config.rate_hz / 1000.0) as usize;
        for task in Task::ALL {
            let sim = run(task, &config, 6);
            // Largest intended acceleration and speed, from the intent's differences.
            let dt = 1.0 / config.rate_hz;
            let intent = &sim.truth.intent;
            let (mut a_max, mut v_max) = (0.0f64, 0.0f64);
            for w in intent.windows(3) {
                for ((prev, now), next) in w[0].iter().zip(&w[1]).zip(&w[2]) {
                    a_max = a_max.max(((next - 2.0 * now + prev) / (dt * dt)).abs());
                    v_max = v_max.max(((next - now) / dt).abs());
                }
            }
            // The error e = p_c - x_r of a PD loop with velocity feed-forward obeys
            // m ë + (K_d + b) ė + K_p e = m p̈_c + b ṗ_c + K_d δv, where δv ≈ a τ_f is
            // the lag of the device's low-pass velocity (τ_f = 1 / (2π f_c)). The
            // defaults are overdamped (no overshoot), so per axis
            // |e| ≤ (m a + b v + K_d a τ_f) / K_p, plus the within-sample hold
            // (v T) and the encoder quantum; √3 combines the three axes.
            let r = &config.robot;
            let tau_f = 1.0 / (2.0 * std::f64::consts::PI * config.device.velocity_cutoff_hz);
            let zeta =
                (r.kd_ns_per_m + r.damping_ns_per_m) / (2.0 * (r.kp_n_per_m * r.mass_kg).sqrt());
            assert!(zeta >= 1.0, "the bound assumes an overdamped follower");
            let per_axis =
                (r.mass_kg * a_max + r.damping_ns_per_m * v_max + r.kd_ns_per_m * a_max * tau_f)
                    / r.kp_n_per_m
                    + v_max * dt
                    + config.device.quantum_m;
            let bound = 3f64.sqrt() * per_axis;
            let errors = tracking_errors(&sim, lag);
            assert!(!errors.is_empty(), "{task}: never in free air");
            let worst = errors.iter().cloned().fold(0.0, f64::max);
            assert!(
                worst <= bound,
                "{task} at {delay_ms} ms: tracking error {worst:.5} m > bound {bound:.5} m"
            );
            if delay_ms >= 5.0 && task == Task::HorizontalMovementFast {
                // Aligned with the delay the robot is much closer than without.
                let rms =
                    |e: &[f64]| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
                let aligned = rms(&errors);
                let unaligned = rms(&tracking_errors(&sim, 0));
                assert!(aligned < 0.75 * unaligned, "{aligned} vs {unaligned}");
            }
        }
    }
}

#[test]
fn the_channels_carry_the_delayed_samples_of_the_other_side() {
    for delay_ms in [0.0, 3.0, 12.0] {
        let config = SimConfig {
            delay_ms,
            ..SimConfig::default()
        };
        let lag = delay_ms as usize;
        let sim = run(Task::TappingMaxStiffnessYZ, &config, 7);
        let gain = config.device.force_gain;
        let max = config.device.max_force_n;
        let mut saturated = 0;
        for i in 0..sim.len() {
            let rendered = xyz(sim.operator_row(i), 6);
            let expected = if i >= lag {
                let f = xyz(sim.robot_row(i - lag), 6).map(|c| c * gain);
                let m = norm(f);
                if m > max {
                    saturated += 1;
                    f.map(|c| c * max / m)
                } else {
                    f
                }
            } else {
                [0.0; 3]
            };
            assert!(dist(rendered, expected) <= 1e-12, "row {i}");
            assert!(norm(rendered) <= max * (1.0 + 1e-12));
        }
        // Hard taps exceed what the device can render.
        assert!(saturated > 0, "no saturated taps at {delay_ms} ms");
    }
}

#[test]
fn the_same_seed_gives_identical_traces_and_another_seed_does_not() {
    let config = SimConfig::default();
    for task in Task::ALL {
        let a = simulate(task, &config, 3.0, 99).unwrap();
        let b = simulate(task, &config, 3.0, 99).unwrap();
        assert_eq!(a, b, "{task}");
        let c = simulate(task, &config, 3.0, 100).unwrap();
        assert_ne!(a.pair.operator, c.pair.operator, "{task}");
        assert_ne!(a.pair.robot, c.pair.robot, "{task}");
    }
}

#[test]
fn any_duration_gives_that_many_samples_and_a_prefix_of_longer_runs() {
    let config = SimConfig::default();
    let short = simulate(Task::DragMaxStiffnessY, &config, 0.0105, 1).unwrap();
    assert_eq!(short.len(), 11);
    let long = simulate(Task::DragMaxStiffnessY, &config, 61.0, 1).unwrap();
    assert_eq!(long.len(), 61_000);
    // Every random stream is consumed in time order, so a shorter run is a
    // prefix of a longer one with the same seed.
    let prefix = |t: &tactile_signal::Trace, n: usize| t.data[..n * t.channels()].to_vec();
    assert_eq!(
        short.pair.operator.data,
        prefix(&long.pair.operator, short.len())
    );
    assert_eq!(short.pair.robot.data, prefix(&long.pair.robot, short.len()));
    assert_eq!(short.truth.touch[..], long.truth.touch[..short.len()]);
}

#[test]
fn device_positions_are_quantised_and_inside_the_workspace() {
    let config = SimConfig {
        device: tactile_sim::DeviceConfig {
            // A workspace smaller than the sweeps, so that the stops are hit.
            workspace_half_width_m: 0.025,
            quantum_m: 2.5e-5,
            ..Default::default()
        },
        environment: tactile_sim::EnvironmentConfig {
            floor_z_m: -0.02,
            wall_y_m: 0.02,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    let half = config.device.workspace_half_width_m;
    let q = config.device.quantum_m;
    for task in [
        Task::HorizontalMovementFast,
        Task::TapAndHoldMaxStiffnessZFast,
    ] {
        let sim = run(task, &config, 8);
        let mut at_stop = 0;
        for i in 0..sim.len() {
            for &p in &sim.operator_row(i)[..3] {
                assert!(
                    p.abs() <= half + 1e-15,
                    "{task} row {i}: {p} outside ±{half}"
                );
                let steps = p / q;
                assert!(
                    (steps - steps.round()).abs() < 1e-6,
                    "{task} row {i}: {p} is not a multiple of {q}"
                );
                if p.abs() >= half - q {
                    at_stop += 1;
                }
            }
        }
        if task == Task::HorizontalMovementFast {
            assert!(at_stop > 0, "the sweeps never reached the stops");
        }
    }
    // The robot is not quantised.
    let sim = run(Task::HorizontalMovementSlow, &SimConfig::default(), 8);
    let q = SimConfig::default().device.quantum_m;
    assert_eq!(
        sim.pair.operator.schema,
        tactile_signal::Schema::paper_default(tactile_signal::Side::Operator)
    );
    assert_eq!(
        sim.pair.robot.schema,
        tactile_signal::Schema::paper_default(tactile_signal::Side::Robot)
    );
    let off_grid = (0..sim.len())
        .filter(|&i| {
            let s = sim.robot_row(i)[0] / q;
            (s - s.round()).abs() > 1e-3
        })
        .count();
    assert!(off_grid > sim.len() / 2);
}

#[test]
fn the_velocity_channel_follows_the_position_channel() {
    let config = SimConfig::default();
    for task in [Task::HorizontalMovementSlow, Task::TappingMaxStiffnessZ] {
        let sim = run(task, &config, 9);
        for (side, trace) in [("operator", &sim.pair.operator), ("robot", &sim.pair.robot)] {
            let row = |i: usize| trace.row(i);
            let n = sim.len();
            // Compare the mean velocity over 20 ms with the position change.
            let mut err = 0.0;
            let mut scale = 0.0;
            for i in (20..n).step_by(20) {
                for k in 0..3 {
                    let dp = (row(i)[k] - row(i - 20)[k]) * config.rate_hz / 20.0;
                    let v: f64 = (i - 19..=i).map(|j| row(j)[3 + k]).sum::<f64>() / 20.0;
                    err += (dp - v).powi(2);
                    scale += dp * dp;
                }
            }
            let rel = (err / scale).sqrt();
            assert!(
                rel < 0.2,
                "{task} {side}: velocity off by {rel:.3} relative"
            );
        }
    }
}

#[test]
fn bad_parameters_and_durations_are_rejected_by_name() {
    let base = SimConfig::default();
    let cases: Vec<(SimConfig, &str)> = vec![
        (
            // A wall this stiff needs a far finer step than 10 per sample.
            SimConfig {
                environment: tactile_sim::EnvironmentConfig {
                    stiffness_n_per_m: 1e8,
                    ..base.environment
                },
                ..base
            },
            "substeps",
        ),
        (
            SimConfig {
                substeps: 0,
                ..base
            },
            "substeps",
        ),
        (
            SimConfig {
                delay_ms: -1.0,
                ..base
            },
            "delay-ms",
        ),
        (
            SimConfig {
                robot: tactile_sim::RobotConfig {
                    mass_kg: 0.0,
                    ..base.robot
                },
                ..base
            },
            "robot.mass-kg",
        ),
        (
            SimConfig {
                hand: tactile_sim::HandConfig {
                    tremor_max_hz: 600.0,
                    ..base.hand
                },
                ..base
            },
            "hand.tremor-max-hz",
        ),
        (
            SimConfig {
                environment: tactile_sim::EnvironmentConfig {
                    wall_y_m: 0.2,
                    ..base.environment
                },
                ..base
            },
            "environment.wall-y-m",
        ),
        (
            SimConfig {
                device: tactile_sim::DeviceConfig {
                    quantum_m: f64::NAN,
                    ..base.device
                },
                ..base
            },
            "device.quantum-m",
        ),
    ];
    for (config, field) in cases {
        match simulate(Task::TappingMaxStiffnessZ, &config, 1.0, 0) {
            Err(SimError::InvalidParameter { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: expected InvalidParameter, got {:?}", other.err()),
        }
    }
    for seconds in [0.0, -1.0, f64::INFINITY, f64::NAN] {
        assert!(matches!(
            simulate(Task::TappingMaxStiffnessZ, &base, seconds, 0),
            Err(SimError::InvalidDuration { .. })
        ));
    }
}

#[test]
fn the_configuration_loads_from_toml_and_rejects_unknown_fields() {
    let config = SimConfig::from_toml_str(
        "delay-ms = 12.5\n[robot]\nkp-n-per-m = 900.0\n[sensor]\nnoise-std-n = 0.01\n",
    )
    .unwrap();
    assert_eq!(config.delay_ms, 12.5);
    assert_eq!(config.robot.kp_n_per_m, 900.0);
    assert_eq!(config.robot.mass_kg, SimConfig::default().robot.mass_kg);
    assert_eq!(config.sensor.noise_std_n, 0.01);
    let text = toml::to_string(&config).unwrap();
    assert_eq!(SimConfig::from_toml_str(&text).unwrap(), config);

    let err = SimConfig::from_toml_str("[robot]\nkp = 900.0\n").unwrap_err();
    assert!(matches!(err, SimError::Toml { .. }));
    assert!(chain(&err).contains("kp"), "{}", chain(&err));
    let err = SimConfig::from_toml_path("/nonexistent/sim.toml").unwrap_err();
    assert!(matches!(err, SimError::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/sim.toml"));
}

#[test]
fn tasks_are_found_by_any_of_their_names() {
    for task in Task::ALL {
        assert_eq!(Task::from_name(task.title()), Some(task));
        assert_eq!(Task::from_name(task.folder()), Some(task));
    }
    assert_eq!(
        Task::from_name("tapping-max-stiffness-y-z"),
        Some(Task::TappingMaxStiffnessYZ)
    );
    assert_eq!(Task::from_name("juggling"), None);
}

mod properties {
    use proptest::prelude::*;
    use tactile_sim::{SimConfig, Task, simulate};

    fn any_config() -> impl Strategy<Value = SimConfig> {
        (
            0.0..20.0f64,
            0.0..0.5f64,
            1e-6..1e-4f64,
            0.03..0.06f64,
            0.0..0.05f64,
            (0.0..0.5f64, 0.3..1.0f64),
        )
            .prop_map(|(delay_ms, gain, quantum, half, noise, (mu, mass))| {
                let mut c = SimConfig {
                    delay_ms,
                    ..SimConfig::default()
                };
                c.device.force_gain = gain;
                c.device.quantum_m = quantum;
                c.device.workspace_half_width_m = half;
                c.sensor.noise_std_n = noise;
                // Far enough above the noise that free air reads zero.
                c.sensor.deadband_n = 8.0 * noise;
                c.environment.friction_coefficient = mu;
                c.robot.mass_kg = mass;
                c
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        #[test]
        fn physical_invariants_hold_for_any_configuration_and_seed(
            config in any_config(),
            task in prop::sample::select(Task::ALL.to_vec()),
            seed in any::<u64>(),
        ) {
            let sim = simulate(task, &config, 2.0, seed).unwrap();
            prop_assert_eq!(sim.len(), 2000);
            let half = config.device.workspace_half_width_m;
            let q = config.device.quantum_m;
            for i in 0..sim.len() {
                let op = sim.operator_row(i);
                let rob = sim.robot_row(i);
                let touch = sim.truth.touch[i];
                let f = sim.truth.contact_force[i];
                for &p in &op[..3] {
                    prop_assert!(p.abs() <= half * (1.0 + 1e-12));
                    prop_assert!(((p / q) - (p / q).round()).abs() < 1e-6);
                }
                let rendered = (op[6] * op[6] + op[7] * op[7] + op[8] * op[8]).sqrt();
                prop_assert!(rendered <= config.device.max_force_n * (1.0 + 1e-12));
                if !touch.any() {
                    prop_assert_eq!(f, [0.0; 3]);
                    prop_assert_eq!(&rob[6..], &[0.0; 3][..]);
                }
                if touch.floor && !touch.wall {
                    prop_assert!(f[2] >= 0.0);
                }
                if touch.wall && !touch.floor {
                    prop_assert!(f[1] <= 0.0);
                }
                prop_assert!(op.iter().chain(rob).all(|v| v.is_finite()));
            }
        }
    }
}

#[test]
fn a_simulated_pair_survives_the_client_server_csv_round_trip() {
    use tactile_signal::{ClientServerOptions, ClockAlignment, read_client_server};
    use tactile_sim::{PaperCsvOptions, write_jittered_client_server};
    let sim = simulate(Task::TappingMaxStiffnessYZ, &SimConfig::default(), 3.0, 11).unwrap();
    let dir = std::env::temp_dir().join(format!("tactile-sim-roundtrip-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (client, server) = (dir.join("Client.csv"), dir.join("Server.csv"));
    let offset_us = 2_500_000;
    let written = PaperCsvOptions {
        server_clock_offset_us: offset_us,
        ..PaperCsvOptions::default()
    };
    write_jittered_client_server(&sim.pair, &client, &server, &written).unwrap();
    let read = read_client_server(
        &client,
        &server,
        &ClientServerOptions {
            alignment: ClockAlignment::ServerOffsetUs(offset_us as f64),
            ..ClientServerOptions::default()
        },
    )
    .unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(read.len(), sim.len());
    for (got, want) in [
        (&read.operator, &sim.pair.operator),
        (&read.robot, &sim.pair.robot),
    ] {
        assert_eq!(got.schema, want.schema);
        for (g, w) in got.data.iter().zip(&want.data) {
            assert!((g - w).abs() <= 1e-12 * (1.0 + w.abs()), "{g} vs {w}");
        }
    }
}

#[test]
fn the_operator_trace_carries_physiological_tremor() {
    let with = SimConfig::default();
    let mut without = with;
    without.hand.tremor_rms_m = 0.0;
    // The script and the tremor draw from separate streams, so the same seed
    // gives the same intent with and without tremor.
    // In free air, so that no force feedback mixes into the difference.
    let a = run(Task::HorizontalMovementSlow, &with, 12);
    let b = run(Task::HorizontalMovementSlow, &without, 12);
    assert_eq!(a.truth.intent, b.truth.intent);
    let rate = with.rate_hz;
    let spectrum = |x: &[f64], f: f64| {
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let (mut re, mut im) = (0.0, 0.0);
        for (i, v) in x.iter().enumerate() {
            let phase = 2.0 * std::f64::consts::PI * f * i as f64 / rate;
            re += (v - mean) * phase.cos();
            im += (v - mean) * phase.sin();
        }
        re * re + im * im
    };
    let x = |s: &Simulation| -> Vec<f64> { (0..s.len()).map(|i| s.operator_row(i)[0]).collect() };
    let difference: Vec<f64> = x(&a).iter().zip(x(&b)).map(|(p, q)| p - q).collect();
    // Where the tremor adds power: the centroid of the difference's spectrum
    // (a single periodogram's peak is too noisy) lies in the tremor band,
    // widened by the resonator's half-bandwidth (1 Hz).
    let freqs: Vec<f64> = (4..=60).map(|k| f64::from(k) * 0.5).collect();
    let powers: Vec<f64> = freqs.iter().map(|&f| spectrum(&difference, f)).collect();
    let centroid =
        freqs.iter().zip(&powers).map(|(f, p)| f * p).sum::<f64>() / powers.iter().sum::<f64>();
    assert!(
        (with.hand.tremor_min_hz - 1.0..=with.hand.tremor_max_hz + 1.0).contains(&centroid),
        "tremor centred at {centroid:.2} Hz"
    );
    // And the tremor dominates the band in the device's deviation from the
    // intent (the raw position leaks the sweeps' low frequencies everywhere).
    let band = |s: &Simulation| -> f64 {
        let residual: Vec<f64> = x(s)
            .iter()
            .zip(&s.truth.intent)
            .map(|(p, i)| p - i[0])
            .collect();
        (16..=24)
            .map(|k| spectrum(&residual, f64::from(k) * 0.5))
            .sum()
    };
    assert!(band(&a) > 10.0 * band(&b), "{} vs {}", band(&a), band(&b));
}
