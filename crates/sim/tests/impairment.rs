//! Statistical and behavioural tests of the network impairments.
//!
//! Every statistical tolerance is `K` standard errors of the estimator (the
//! binomial / CLT standard error for independent draws, the Markov-chain
//! asymptotic variance or batch means for correlated ones); the seeds are
//! fixed, so the tests are deterministic, and `K = 5` makes a false failure
//! for a fresh seed a one-in-a-million event.

use proptest::prelude::*;
use tactile_sim::{
    Impairment, ImpairmentConfig, ImpairmentError, JitterConfig, LossConfig, Schedule, Timeliness,
};

const K: f64 = 5.0;
const MS: u64 = 1_000_000;

fn schedule(config: ImpairmentConfig, n: usize, seed: u64) -> Schedule {
    config
        .validate()
        .expect("valid config")
        .schedule(n, MS, seed)
        .expect("positive period")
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

fn lost(s: &Schedule) -> Vec<bool> {
    s.fates().iter().map(|f| f.is_lost()).collect()
}

fn burst_lengths(lost: &[bool]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut run = 0;
    for &l in lost {
        if l {
            run += 1;
        } else if run > 0 {
            out.push(run);
            run = 0;
        }
    }
    out
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Batch-means estimate of a statistic and its standard error for a
/// correlated series: the series is cut into `batches` contiguous pieces,
/// the statistic is computed per piece, and the spread of the pieces gives
/// the standard error of their mean.
fn batch_means(series: &[bool], batches: usize, stat: impl Fn(&[bool]) -> f64) -> (f64, f64) {
    let size = series.len() / batches;
    let values: Vec<f64> = series.chunks_exact(size).map(stat).collect();
    let m = mean(&values);
    let var = values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (values.len() - 1) as f64;
    (m, (var / values.len() as f64).sqrt())
}

fn delays_ms(s: &Schedule) -> Vec<f64> {
    let mut d: Vec<f64> = s
        .fates()
        .iter()
        .filter_map(|f| f.delay_ns)
        .map(|ns| ns as f64 / MS as f64)
        .collect();
    d.sort_by(f64::total_cmp);
    d
}

fn empirical_quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() as f64 * q) as usize).min(sorted.len() - 1)]
}

fn gilbert(p: f64, r: f64, hg: f64, hb: f64) -> ImpairmentConfig {
    ImpairmentConfig {
        loss: LossConfig::GilbertElliott {
            p_good_to_bad: p,
            p_bad_to_good: r,
            loss_in_good: hg,
            loss_in_bad: hb,
        },
        ..Default::default()
    }
}

#[test]
fn bernoulli_loss_rate_and_burst_length_match_the_configuration() {
    let h = 0.05;
    let n = 400_000;
    let config = ImpairmentConfig {
        loss: LossConfig::Bernoulli { probability: h },
        ..Default::default()
    };
    let model = config.validate().unwrap();
    let lost = lost(&schedule(config, n, 7));
    let rate = lost.iter().filter(|&&l| l).count() as f64 / n as f64;
    let se = (h * (1.0 - h) / n as f64).sqrt();
    assert!((rate - h).abs() < K * se, "rate {rate} vs {h} ± {}", K * se);
    assert_eq!(model.loss_rate(), h);

    // Burst lengths are geometric: mean 1/(1-h), variance h/(1-h)².
    let bursts = burst_lengths(&lost);
    let expected = model.mean_loss_burst_length().unwrap();
    assert!((expected - 1.0 / (1.0 - h)).abs() < 1e-12);
    let m = mean(&bursts.iter().map(|&b| b as f64).collect::<Vec<_>>());
    let se = (h / (1.0 - h).powi(2) / bursts.len() as f64).sqrt();
    assert!((m - expected).abs() < K * se, "burst {m} vs {expected}");
}

#[test]
fn gilbert_elliott_loss_rate_and_burst_length_match_the_chain() {
    let (p, r) = (0.01, 0.2);
    let n = 1_000_000;
    let config = gilbert(p, r, 0.0, 1.0);
    let model = config.validate().unwrap();
    let lost = lost(&schedule(config, n, 11));

    let pi_b = p / (p + r);
    assert!((model.loss_rate() - pi_b).abs() < 1e-15);
    // Asymptotic variance of the mean of a two-state chain's indicator:
    // π_B π_G (1 + λ) / (1 - λ), with λ = 1 - p - r its second eigenvalue.
    let lambda = 1.0 - p - r;
    let se = (pi_b * (1.0 - pi_b) * (1.0 + lambda) / (1.0 - lambda) / n as f64).sqrt();
    let rate = lost.iter().filter(|&&l| l).count() as f64 / n as f64;
    assert!(
        (rate - pi_b).abs() < K * se,
        "rate {rate} vs {pi_b} ± {}",
        K * se
    );

    // With h_G = 0, h_B = 1 a burst is a sojourn in B: geometric with mean 1/r.
    let expected = model.mean_loss_burst_length().unwrap();
    assert!((expected - 1.0 / r).abs() < 1e-12);
    assert_eq!(model.mean_bad_state_length(), Some(1.0 / r));
    let bursts = burst_lengths(&lost);
    let m = mean(&bursts.iter().map(|&b| b as f64).collect::<Vec<_>>());
    let se = ((1.0 - r) / (r * r) / bursts.len() as f64).sqrt();
    assert!(
        (m - expected).abs() < K * se,
        "burst {m} vs {expected} ± {}",
        K * se
    );
}

#[test]
fn gilbert_elliott_with_leaky_states_matches_the_closed_form() {
    let config = gilbert(0.02, 0.1, 0.01, 0.6);
    let model = config.validate().unwrap();
    let lost = lost(&schedule(config, 2_000_000, 3));

    let (rate, se) = batch_means(&lost, 200, |b| {
        b.iter().filter(|&&l| l).count() as f64 / b.len() as f64
    });
    let expected = model.loss_rate();
    assert!(
        (rate - expected).abs() < K * se,
        "rate {rate} vs {expected} ± {}",
        K * se
    );

    // Ratio estimator: losses per burst start, per batch.
    let (burst, se) = batch_means(&lost, 200, |b| {
        let bursts = burst_lengths(b);
        bursts.iter().sum::<usize>() as f64 / bursts.len() as f64
    });
    let expected = model.mean_loss_burst_length().unwrap();
    assert!(
        (burst - expected).abs() < K * se,
        "burst {burst} vs {expected} ± {}",
        K * se
    );
    // A leaky bad state makes bursts shorter than the bad-state sojourn.
    assert!(expected < model.mean_bad_state_length().unwrap());
}

// Standard normal quantiles z_q and density φ(z_q), from tables.
const NORMAL_QUANTILES: [(f64, f64); 5] = [
    (0.1, -1.281_551_565_544_600_5),
    (0.25, -0.674_489_750_196_081_7),
    (0.5, 0.0),
    (0.9, 1.281_551_565_544_600_5),
    (0.99, 2.326_347_874_040_840_8),
];

fn phi(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

#[test]
fn normal_jitter_delay_quantiles_match_the_configuration() {
    let (base, sigma) = (10.0, 1.0);
    let n = 200_000;
    let config = ImpairmentConfig {
        delay: tactile_sim::DelayConfig {
            base_ms: base,
            jitter: JitterConfig::Normal { std_ms: sigma },
        },
        ..Default::default()
    };
    let d = delays_ms(&schedule(config, n, 5));
    for (q, z) in NORMAL_QUANTILES {
        let expected = base + sigma * z;
        // Standard error of a sample quantile: √(q(1-q)/n) / f(x_q).
        let se = (q * (1.0 - q) / n as f64).sqrt() / (phi(z) / sigma);
        let got = empirical_quantile(&d, q);
        // Delays are rounded to whole nanoseconds.
        assert!(
            (got - expected).abs() < K * se + 1e-6,
            "q{q}: {got} vs {expected} ± {}",
            K * se
        );
    }
}

#[test]
fn normal_jitter_is_truncated_at_zero_by_resampling_not_clipping() {
    let (base, sigma) = (0.5, 1.0);
    let n = 200_000;
    let config = ImpairmentConfig {
        delay: tactile_sim::DelayConfig {
            base_ms: base,
            jitter: JitterConfig::Normal { std_ms: sigma },
        },
        ..Default::default()
    };
    let d = delays_ms(&schedule(config, n, 9));
    assert!(d[0] >= 0.0);
    // Truncated normal: P(d ≤ base) = (Φ(0) - Φ(-b/σ)) / (1 - Φ(-b/σ)), Φ(-0.5) from tables.
    // Clipping would instead put Φ(-0.5) ≈ 0.31 of the mass at exactly zero.
    let phi_m = 0.308_537_538_725_986_9;
    let expected = (0.5 - phi_m) / (1.0 - phi_m);
    let got = d.iter().filter(|&&x| x <= base).count() as f64 / n as f64;
    let se = (expected * (1.0 - expected) / n as f64).sqrt();
    assert!((got - expected).abs() < K * se, "{got} vs {expected}");
    let at_zero = d.iter().filter(|&&x| x == 0.0).count();
    assert!(at_zero < 10, "{at_zero} delays at exactly zero");
}

#[test]
fn pareto_jitter_delay_quantiles_match_the_configuration() {
    let (base, scale, shape) = (2.0, 0.5, 2.5);
    let n = 200_000;
    let config = ImpairmentConfig {
        delay: tactile_sim::DelayConfig {
            base_ms: base,
            jitter: JitterConfig::Pareto {
                scale_ms: scale,
                shape,
            },
        },
        ..Default::default()
    };
    let d = delays_ms(&schedule(config, n, 13));
    assert!(d[0] >= base - 1e-6);
    for q in [0.1f64, 0.5, 0.9, 0.99, 0.999] {
        let j = scale * ((1.0 - q).powf(-1.0 / shape) - 1.0);
        let density = shape / scale * (1.0 + j / scale).powf(-(shape + 1.0));
        let se = (q * (1.0 - q) / n as f64).sqrt() / density;
        let got = empirical_quantile(&d, q);
        assert!(
            (got - (base + j)).abs() < K * se + 1e-6,
            "q{q}: {got} vs {} ± {}",
            base + j,
            K * se
        );
    }
}

#[test]
fn jitter_alone_reorders_neighbours_at_the_predicted_rate() {
    // Sample n+1 overtakes n when d_n - d_{n+1} > T, d_n - d_{n+1} ~ N(0, 2σ²):
    // P = 1 - Φ(T / (σ√2)) = 1 - Φ(1/√2) with T = σ = 1 ms.
    let expected = 1.0 - 0.760_249_938_963_195_4;
    let config = ImpairmentConfig {
        delay: tactile_sim::DelayConfig {
            base_ms: 20.0,
            jitter: JitterConfig::Normal { std_ms: 1.0 },
        },
        ..Default::default()
    };
    let s = schedule(config, 400_000, 17);
    let overtakes: Vec<bool> = (0..s.len() - 1)
        .map(|i| s.arrival_ns(i + 1).unwrap() < s.arrival_ns(i).unwrap())
        .collect();
    let (got, se) = batch_means(&overtakes, 200, |b| {
        b.iter().filter(|&&o| o).count() as f64 / b.len() as f64
    });
    assert!(
        (got - expected).abs() < K * se,
        "{got} vs {expected} ± {}",
        K * se
    );
    assert!(s.reordered_fraction() > 0.0);

    let constant = ImpairmentConfig {
        delay: tactile_sim::DelayConfig {
            base_ms: 20.0,
            jitter: JitterConfig::None,
        },
        ..Default::default()
    };
    assert_eq!(schedule(constant, 10_000, 17).reordered_fraction(), 0.0);
}

#[test]
fn held_back_samples_arrive_after_their_successors() {
    let p = 0.02;
    let n = 200_000;
    let config = ImpairmentConfig {
        delay: tactile_sim::DelayConfig {
            base_ms: 5.0,
            jitter: JitterConfig::None,
        },
        reorder: tactile_sim::ReorderConfig {
            probability: p,
            extra_delay_ms: 2.5,
        },
        ..Default::default()
    };
    let s = schedule(config, n, 19);
    let held: Vec<usize> = (0..n).filter(|&i| s.fates()[i].held_back).collect();
    let se = (p * (1.0 - p) / n as f64).sqrt();
    let rate = held.len() as f64 / n as f64;
    assert!((rate - p).abs() < K * se, "{rate} vs {p}");
    for &i in held.iter().filter(|&&i| i + 2 < n) {
        assert_eq!(s.arrival_ns(i), Some((i as u64 + 5) * MS + MS / 2 * 5));
        // Held 2.5 ms: overtaken by the next two samples, not by the third.
        if !s.fates()[i + 1].held_back {
            assert!(s.arrival_ns(i + 1) < s.arrival_ns(i));
        }
        if !s.fates()[i + 2].held_back {
            assert!(s.arrival_ns(i + 2) < s.arrival_ns(i));
        }
        if i + 3 < n {
            assert!(s.arrival_ns(i + 3) > s.arrival_ns(i));
        }
    }
    let order = s.deliveries();
    assert_eq!(order.len(), n);
    assert!(order.windows(2).all(|w| w[0].arrival_ns <= w[1].arrival_ns));
}

#[test]
fn duplicates_come_only_from_delivered_samples_at_the_configured_rate() {
    let (h, p) = (0.1, 0.05);
    let n = 200_000;
    let config = ImpairmentConfig {
        loss: LossConfig::Bernoulli { probability: h },
        delay: tactile_sim::DelayConfig {
            base_ms: 3.0,
            jitter: JitterConfig::Normal { std_ms: 0.5 },
        },
        duplicate: tactile_sim::DuplicateConfig { probability: p },
        ..Default::default()
    };
    let s = schedule(config, n, 23);
    let delivered: Vec<_> = s.fates().iter().filter(|f| !f.is_lost()).collect();
    assert!(
        s.fates()
            .iter()
            .filter(|f| f.is_lost())
            .all(|f| f.duplicate_delay_ns.is_none())
    );
    let dup = delivered
        .iter()
        .filter(|f| f.duplicate_delay_ns.is_some())
        .count();
    let m = delivered.len() as f64;
    let se = (p * (1.0 - p) / m).sqrt();
    assert!((dup as f64 / m - p).abs() < K * se);
    assert_eq!(s.deliveries().len(), delivered.len() + dup);
    for f in &delivered {
        let e = f.earliest_delay_ns().unwrap();
        assert!(e <= f.delay_ns.unwrap());
        if let Some(d) = f.duplicate_delay_ns {
            assert!(e <= d);
        }
    }
}

#[test]
fn samples_are_classified_against_the_deadline() {
    let config = ImpairmentConfig {
        loss: LossConfig::Bernoulli { probability: 0.2 },
        delay: tactile_sim::DelayConfig {
            base_ms: 5.0,
            jitter: JitterConfig::None,
        },
        ..Default::default()
    };
    let s = schedule(config, 10_000, 29);
    let lost = s.fates().iter().filter(|f| f.is_lost()).count();
    let early = s.counts(5 * MS - 1);
    assert_eq!(
        (early.on_time, early.late, early.lost),
        (0, 10_000 - lost, lost)
    );
    let exact = s.counts(5 * MS);
    assert_eq!(
        (exact.on_time, exact.late, exact.lost),
        (10_000 - lost, 0, lost)
    );
    let classes = s.classify(5 * MS);
    for (f, c) in s.fates().iter().zip(&classes) {
        assert_eq!(*c == Timeliness::Lost, f.is_lost());
    }
    assert_eq!(Timeliness::classify(None, 10), Timeliness::Lost);
    assert_eq!(Timeliness::classify(Some(10), 10), Timeliness::OnTime);
    assert_eq!(Timeliness::classify(Some(11), 10), Timeliness::Late);
}

fn busy_config() -> ImpairmentConfig {
    ImpairmentConfig::from_toml_str(
        r#"
        [loss]
        model = "gilbert-elliott"
        p-good-to-bad = 0.01
        p-bad-to-good = 0.25
        loss-in-good = 0.001
        loss-in-bad = 0.9

        [delay]
        base-ms = 5.0
        jitter = { model = "pareto", scale-ms = 0.5, shape = 2.5 }

        [reorder]
        probability = 0.01
        extra-delay-ms = 3.0

        [duplicate]
        probability = 0.01
        "#,
    )
    .expect("the documented example parses")
}

#[test]
fn the_same_seed_gives_the_same_fates_and_another_seed_does_not() {
    let config = busy_config();
    let a = schedule(config, 50_000, 42);
    assert_eq!(a, schedule(config, 50_000, 42));
    assert_ne!(a, schedule(config, 50_000, 43));

    let mut link = config.validate().unwrap().link(42);
    let streamed: Vec<_> = (0..50_000).map(|_| link.transmit()).collect();
    assert_eq!(streamed, a.fates());
    assert_eq!(link.next_sequence(), 50_000);
}

#[test]
fn changing_the_loss_model_keeps_the_delays_of_survivors() {
    let mut config = busy_config();
    let a = schedule(config, 20_000, 1);
    config.loss = LossConfig::None;
    let b = schedule(config, 20_000, 1);
    for (fa, fb) in a.fates().iter().zip(b.fates()) {
        if let Some(d) = fa.delay_ns {
            assert_eq!(Some(d), fb.delay_ns);
        }
    }
}

#[test]
fn bad_configurations_name_the_offending_field() {
    let unknown =
        ImpairmentConfig::from_toml_str("[loss]\nmodel = \"bernoulli\"\nprobabilty = 0.1\n");
    let err = unknown.unwrap_err();
    assert!(matches!(err, ImpairmentError::Toml { .. }));
    assert!(chain(&err).contains("probabilty"), "{}", chain(&err));

    let unknown_section = ImpairmentConfig::from_toml_str("[latency]\nbase-ms = 1.0\n");
    assert!(chain(&unknown_section.unwrap_err()).contains("latency"));

    let cases = [
        (gilbert(0.0, 0.5, 0.0, 1.0), "loss.p-good-to-bad"),
        (gilbert(0.1, 1.5, 0.0, 1.0), "loss.p-bad-to-good"),
        (gilbert(0.1, 0.5, -0.1, 1.0), "loss.loss-in-good"),
        (
            ImpairmentConfig {
                loss: LossConfig::Bernoulli {
                    probability: f64::NAN,
                },
                ..Default::default()
            },
            "loss.probability",
        ),
        (
            ImpairmentConfig {
                delay: tactile_sim::DelayConfig {
                    base_ms: -1.0,
                    jitter: JitterConfig::None,
                },
                ..Default::default()
            },
            "delay.base-ms",
        ),
        (
            ImpairmentConfig {
                delay: tactile_sim::DelayConfig {
                    base_ms: 1.0,
                    jitter: JitterConfig::Pareto {
                        scale_ms: 1.0,
                        shape: 0.0,
                    },
                },
                ..Default::default()
            },
            "delay.jitter.shape",
        ),
        (
            ImpairmentConfig {
                reorder: tactile_sim::ReorderConfig {
                    probability: 0.1,
                    extra_delay_ms: 0.0,
                },
                ..Default::default()
            },
            "reorder.extra-delay-ms",
        ),
    ];
    for (config, field) in cases {
        match config.validate() {
            Err(ImpairmentError::InvalidParameter { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: expected InvalidParameter, got {other:?}"),
        }
    }
    assert!(matches!(
        Impairment::ideal().schedule(10, 0, 0),
        Err(ImpairmentError::ZeroPeriod)
    ));
}

#[test]
fn a_missing_config_file_is_an_io_error_naming_the_path() {
    let err = ImpairmentConfig::from_toml_path("/nonexistent/impair.toml").unwrap_err();
    assert!(matches!(err, ImpairmentError::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/impair.toml"));
}

#[test]
fn the_configuration_round_trips_through_toml() {
    let config = busy_config();
    let text = toml::to_string(&config).unwrap();
    assert_eq!(ImpairmentConfig::from_toml_str(&text).unwrap(), config);
    assert_eq!(
        ImpairmentConfig::from_toml_str("").unwrap(),
        ImpairmentConfig::default()
    );
}

fn any_config() -> impl Strategy<Value = ImpairmentConfig> {
    let loss = prop_oneof![
        Just(LossConfig::None),
        (0.0..=1.0f64).prop_map(|probability| LossConfig::Bernoulli { probability }),
        (0.001..=1.0f64, 0.001..=1.0f64, 0.0..=1.0f64, 0.0..=1.0f64).prop_map(|(p, r, hg, hb)| {
            LossConfig::GilbertElliott {
                p_good_to_bad: p,
                p_bad_to_good: r,
                loss_in_good: hg,
                loss_in_bad: hb,
            }
        }),
    ];
    let jitter = prop_oneof![
        Just(JitterConfig::None),
        (0.01..5.0f64).prop_map(|std_ms| JitterConfig::Normal { std_ms }),
        (0.01..5.0f64, 0.2..5.0f64)
            .prop_map(|(scale_ms, shape)| JitterConfig::Pareto { scale_ms, shape }),
    ];
    (
        loss,
        0.0..20.0f64,
        jitter,
        0.0..=1.0f64,
        0.01..10.0f64,
        0.0..=1.0f64,
    )
        .prop_map(
            |(loss, base_ms, jitter, reorder, extra, dup)| ImpairmentConfig {
                loss,
                delay: tactile_sim::DelayConfig { base_ms, jitter },
                reorder: tactile_sim::ReorderConfig {
                    probability: reorder,
                    extra_delay_ms: extra,
                },
                duplicate: tactile_sim::DuplicateConfig { probability: dup },
            },
        )
}

proptest! {
    #[test]
    fn classification_partitions_the_stream_and_is_monotone_in_the_budget(
        config in any_config(),
        seed in any::<u64>(),
        budget_ms in 0.0..30.0f64,
    ) {
        let s = schedule(config, 2_000, seed);
        let budget = (budget_ms * 1e6) as u64;
        let c = s.counts(budget);
        prop_assert_eq!(c.on_time + c.late + c.lost, s.len());
        let looser = s.counts(budget + 5 * MS);
        prop_assert!(looser.on_time >= c.on_time);
        prop_assert_eq!(looser.lost, c.lost);
        for (i, f) in s.fates().iter().enumerate() {
            prop_assert_eq!(f.sequence, i as u64);
            if f.is_lost() {
                prop_assert!(f.duplicate_delay_ns.is_none() && !f.held_back);
            }
        }
    }
}
