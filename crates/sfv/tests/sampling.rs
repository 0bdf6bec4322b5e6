//! The permutation-sampling estimator: unbiased, with honest standard
//! errors, reproducible from its seed, and usable beyond any table.

mod reference;

use std::sync::atomic::{AtomicU64, Ordering};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reference::names;
use tactile_sfv::{
    Coalition, OracleError, Parallelism, SamplingOptions, SfvError, SubsetScores,
    sample_permutations, try_sample_permutations,
};

/// A seeded random game of `m` players, tabulated.
fn random_game(m: usize, seed: u64) -> SubsetScores {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Scores grow with coalition size, like accuracies, plus noise.
    let v = (0..1usize << m)
        .map(|s: usize| s.count_ones() as f64 / m as f64 + 0.2 * rng.random::<f64>())
        .collect();
    SubsetScores::new(names(m), v).unwrap()
}

fn lookup(scores: &SubsetScores) -> impl Fn(Coalition) -> f64 + Sync + '_ {
    |s| scores.score(s).unwrap()
}

#[test]
fn estimates_lie_within_a_few_standard_errors_of_the_exact_values() {
    let scores = random_game(9, 7);
    let exact = scores.shapley();
    for antithetic in [false, true] {
        let options = SamplingOptions::new(4000, 11).antithetic(antithetic);
        let est = sample_permutations(names(9), lookup(&scores), options).unwrap();
        for i in 0..9 {
            let (e, se, x) = (est.values()[i], est.standard_errors()[i], exact.values()[i]);
            // Contributions vary by about 0.2, so about 0.2 / sqrt(4000).
            assert!(se > 0.0 && se < 0.01, "se {se}");
            assert!(
                (e - x).abs() <= 4.0 * se,
                "player {i} (antithetic {antithetic}): {e} vs {x}, se {se}"
            );
        }
    }
}

#[test]
fn standard_errors_shrink_like_one_over_root_n() {
    let scores = random_game(8, 3);
    let se = |n| {
        let est =
            sample_permutations(names(8), lookup(&scores), SamplingOptions::new(n, 5)).unwrap();
        est.standard_errors().iter().sum::<f64>()
    };
    let ratio = se(6400) / se(400);
    assert!((ratio - 0.25).abs() < 0.05, "ratio {ratio}");
}

#[test]
fn antithetic_pairs_cancel_the_order_effect_of_a_size_driven_game() {
    // v depends on |S| only through a convex curve: a player's contribution
    // grows with its position, and reversing the order mirrors the position.
    let m = 10;
    let v = |s: Coalition| (s.len() as f64).powi(2);
    let plain = sample_permutations(names(m), v, SamplingOptions::new(400, 1)).unwrap();
    let paired =
        sample_permutations(names(m), v, SamplingOptions::new(400, 1).antithetic(true)).unwrap();
    let total = |x: &[f64]| x.iter().sum::<f64>();
    assert!(total(paired.standard_errors()) < 0.5 * total(plain.standard_errors()));
    for &phi in paired.values() {
        assert!((phi - m as f64).abs() <= 4.0 * paired.standard_errors()[0] + 1e-9);
    }
}

#[test]
fn estimates_are_reproducible_from_the_seed_on_any_thread_count() {
    let scores = random_game(9, 2);
    let options = SamplingOptions::new(300, 42).antithetic(true);
    let sequential = sample_permutations(names(9), lookup(&scores), options).unwrap();
    for threads in [1, 2, 4] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let parallel = pool
            .install(|| {
                sample_permutations(
                    names(9),
                    lookup(&scores),
                    options.parallelism(Parallelism::Rayon),
                )
            })
            .unwrap();
        assert_eq!(parallel, sequential, "{threads} threads");
    }
    let other_seed =
        sample_permutations(names(9), lookup(&scores), SamplingOptions::new(300, 43)).unwrap();
    assert_ne!(other_seed.values(), sequential.values());
}

#[test]
fn each_permutation_costs_m_minus_one_evaluations_plus_two_overall() {
    let calls = AtomicU64::new(0);
    let m = 9;
    let est = sample_permutations(
        names(m),
        |s| {
            calls.fetch_add(1, Ordering::Relaxed);
            s.len() as f64
        },
        SamplingOptions::new(50, 0),
    )
    .unwrap();
    assert_eq!(est.evaluations(), 2 + 50 * (m as u64 - 1));
    assert_eq!(calls.load(Ordering::Relaxed), est.evaluations());
    assert_eq!(est.permutations(), 50);
}

#[test]
fn the_estimates_are_efficient_up_to_rounding() {
    let scores = random_game(9, 9);
    let est = sample_permutations(names(9), lookup(&scores), SamplingOptions::new(64, 3)).unwrap();
    let v = scores.scores();
    let total: f64 = est.values().iter().sum();
    assert!((total - (v[v.len() - 1] - v[0])).abs() < 1e-12);
}

#[test]
fn forty_players_are_estimated_without_a_table() {
    // An additive game is recovered exactly (a player's contribution never
    // varies), a glove game within a few standard errors.
    let m = 40;
    let worth: Vec<f64> = (0..m).map(|i| 0.01 * i as f64).collect();
    let additive = |s: Coalition| s.members().map(|i| worth[i]).sum::<f64>();
    let est = sample_permutations(names(m), additive, SamplingOptions::new(20, 8)).unwrap();
    for (i, &w) in worth.iter().enumerate() {
        assert!((est.values()[i] - w).abs() < 1e-12);
        assert!(est.standard_errors()[i] < 1e-12);
    }
    // One left glove, 39 right gloves: phi_left = 39/40.
    let glove = |s: Coalition| {
        let left = usize::from(s.contains(0));
        left.min(s.len() - left) as f64
    };
    let est = sample_permutations(names(m), glove, SamplingOptions::new(2000, 4)).unwrap();
    let (e, se) = (est.values()[0], est.standard_errors()[0]);
    assert!((e - 39.0 / 40.0).abs() <= 4.0 * se, "{e} ± {se}");
}

#[test]
fn invalid_permutation_counts_are_refused() {
    let v = |s: Coalition| s.len() as f64;
    for options in [
        SamplingOptions::new(0, 0),
        SamplingOptions::new(1, 0),
        SamplingOptions::new(2, 0).antithetic(true),
        SamplingOptions::new(7, 0).antithetic(true),
    ] {
        let err = sample_permutations(names(3), v, options).unwrap_err();
        assert!(
            matches!(err, SfvError::InvalidPermutationCount { .. }),
            "{err}"
        );
    }
    let err = sample_permutations(names(65), v, SamplingOptions::new(10, 0)).unwrap_err();
    assert!(matches!(
        err,
        SfvError::TooManyPlayers {
            players: 65,
            max: 64,
            ..
        }
    ));
}

#[test]
fn a_failing_or_non_finite_oracle_is_reported_with_its_coalition() {
    let err = sample_permutations(
        names(4),
        |s| if s.len() == 4 { f64::NAN } else { 0.0 },
        SamplingOptions::new(10, 0),
    )
    .unwrap_err();
    assert!(
        matches!(&err, SfvError::NonFiniteScore { coalition, .. } if coalition.bits() == 15),
        "{err}"
    );
    let err = try_sample_permutations(
        names(4),
        |s| {
            if s.len() == 2 {
                Err("out of memory")
            } else {
                Ok(0.0)
            }
        },
        SamplingOptions::new(10, 0).parallelism(Parallelism::Rayon),
    )
    .unwrap_err();
    assert!(matches!(err, OracleError::Failed { coalition, .. } if coalition.len() == 2));
}

#[test]
fn one_player_gets_the_whole_gain_and_no_players_get_nothing() {
    let est = sample_permutations(
        names(1),
        |s| 2.0 * s.len() as f64,
        SamplingOptions::new(5, 0),
    )
    .unwrap();
    assert_eq!(est.values(), [2.0]);
    assert_eq!(est.standard_errors(), [0.0]);
    let none = sample_permutations(Vec::new(), |_| 1.0, SamplingOptions::new(5, 0)).unwrap();
    assert!(none.values().is_empty());
    assert_eq!(none.evaluations(), 0);
}
