//! Games whose Shapley values, Banzhaf values and interactions are known in
//! closed form.

mod reference;

use reference::{names, tolerance};
use tactile_sfv::{Coalition, Parallelism, SubsetScores, evaluate_all};

fn tabulate(m: usize, v: impl Fn(Coalition) -> f64 + Sync) -> SubsetScores {
    evaluate_all(names(m), v, Parallelism::Sequential)
        .unwrap()
        .into_scores()
}

fn binomial(n: u64, k: u64) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

fn factorial(n: u64) -> f64 {
    (1..=n).map(|k| k as f64).product()
}

fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: {got} vs {want} (tol {tol})"
    );
}

#[test]
fn an_additive_game_pays_each_player_its_own_worth() {
    let m = 14;
    let worth: Vec<f64> = (0..m).map(|i| (i as f64 * 0.37).sin()).collect();
    let w = worth.clone();
    let scores = tabulate(m, move |s| s.members().map(|i| w[i]).sum());
    let tol = tolerance(m, worth.iter().map(|x| x.abs()).sum());
    let phi = scores.shapley();
    let beta = scores.banzhaf();
    let matrix = scores.interaction_matrix();
    for (i, &worth) in worth.iter().enumerate() {
        assert_close(phi.values()[i], worth, tol, "shapley");
        assert_close(beta.values()[i], worth, tol, "banzhaf");
        for j in (0..m).filter(|&j| j != i) {
            assert_close(matrix.get(i, j).unwrap(), 0.0, tol, "interaction");
        }
    }
}

/// One player holds a left glove, `r` hold a right glove; a pair is worth 1.
/// `phi_left = r/(r+1)`, `phi_right = 1/(r(r+1))`.
#[test]
fn the_glove_game_pays_the_scarce_glove_most() {
    for r in 1..=9 {
        let m = r + 1;
        let scores = tabulate(m, |s| {
            let left = usize::from(s.contains(0));
            let right = s.len() - left;
            left.min(right) as f64
        });
        let tol = tolerance(m, 1.0);
        let phi = scores.shapley();
        let rf = r as f64;
        assert_close(phi.values()[0], rf / (rf + 1.0), tol, "left glove");
        for i in 1..m {
            assert_close(phi.values()[i], 1.0 / (rf * (rf + 1.0)), tol, "right glove");
        }
        // Banzhaf: the left glove swings whenever a right glove is present,
        // a right glove only when it is the sole one with the left.
        let beta = scores.banzhaf();
        let half = 2f64.powi(r as i32);
        assert_close(beta.values()[0], (half - 1.0) / half, tol, "left banzhaf");
        for i in 1..m {
            assert_close(beta.values()[i], 1.0 / half, tol, "right banzhaf");
        }
        // Right gloves substitute for each other; left and right complement.
        if r >= 2 {
            assert!(scores.interaction(1, 2).unwrap() < 0.0);
        }
        assert!(scores.interaction(0, 1).unwrap() > 0.0);
    }
}

#[test]
fn symmetric_gloves_share_equally() {
    let scores = tabulate(4, |s| {
        let left = usize::from(s.contains(0)) + usize::from(s.contains(1));
        (left.min(s.len() - left)) as f64
    });
    for &phi in scores.shapley().values() {
        assert_close(phi, 0.5, tolerance(4, 2.0), "glove");
    }
}

/// Simple majority of an odd number `n = 2k + 1` of voters:
/// `phi = 1/n`, `beta = C(2k, k) / 2^(2k)`.
#[test]
fn majority_voting_pays_every_voter_the_same() {
    for n in [1usize, 3, 5, 9, 13] {
        let scores = tabulate(n, |s| f64::from(u8::from(2 * s.len() > n)));
        let k = (n / 2) as u64;
        let tol = tolerance(n, 1.0);
        for (&phi, &beta) in scores
            .shapley()
            .values()
            .iter()
            .zip(scores.banzhaf().values())
        {
            assert_close(phi, 1.0 / n as f64, tol, "majority shapley");
            assert_close(
                beta,
                binomial(2 * k, k) / 2f64.powi(2 * k as i32),
                tol,
                "majority banzhaf",
            );
        }
    }
}

/// The weighted vote [51; 50, 49, 1]: the largest voter needs any partner.
#[test]
fn weighted_voting_differs_from_the_weights() {
    let weights = [50, 49, 1];
    let scores = tabulate(3, |s| {
        f64::from(u8::from(s.members().map(|i| weights[i]).sum::<u32>() >= 51))
    });
    let tol = tolerance(3, 1.0);
    let phi = scores.shapley();
    let beta = scores.banzhaf();
    for (i, (p, b)) in [(2.0 / 3.0, 0.75), (1.0 / 6.0, 0.25), (1.0 / 6.0, 0.25)]
        .into_iter()
        .enumerate()
    {
        assert_close(phi.values()[i], p, tol, "shapley");
        assert_close(beta.values()[i], b, tol, "banzhaf");
    }
}

/// The UN Security Council: 5 permanent members with a veto, 10 others,
/// 9 votes including all 5 permanent ones pass a resolution. A non-permanent
/// member is pivotal when the 5 permanent and exactly 3 of the other 9
/// non-permanent members precede it: `phi = C(9,3) 8! 6! / 15!` (about 0.00186).
#[test]
fn the_security_council_gives_the_veto_powers_almost_everything() {
    let m = 15;
    let scores = tabulate(m, |s| {
        let permanent = (0..5).all(|i| s.contains(i));
        f64::from(u8::from(permanent && s.len() >= 9))
    });
    let tol = tolerance(m, 1.0);
    let non_permanent = binomial(9, 3) * factorial(8) * factorial(6) / factorial(15);
    let permanent = (1.0 - 10.0 * non_permanent) / 5.0;
    let phi = scores.shapley();
    for i in 0..m {
        let want = if i < 5 { permanent } else { non_permanent };
        assert_close(phi.values()[i], want, tol, "shapley");
    }
    assert!((non_permanent - 0.001_865).abs() < 1e-6);
    // Swings: a permanent member with the other 4 and at least 4 of the 10;
    // a non-permanent one with all 5 and exactly 3 of the other 9.
    let swings_permanent: f64 = (4..=10).map(|k| binomial(10, k)).sum();
    let beta = scores.banzhaf();
    for i in 0..m {
        let want = if i < 5 {
            swings_permanent
        } else {
            binomial(9, 3)
        } / 2f64.powi(14);
        assert_close(beta.values()[i], want, tol, "banzhaf");
    }
}

/// The unanimity game on `T`: worth 1 exactly when all of `T` are present.
/// `phi_i = 1/|T|` and `beta_i = 2^-(|T|-1)` on `T`, and
/// `I_ij = 1/(|T| - 1)` for `i, j` in `T` (Grabisch's index of a pair in a
/// unanimity game is `1/(|T| - |A| + 1)` for `A` in `T`); zero elsewhere.
#[test]
fn a_unanimity_game_splits_evenly_among_its_carriers() {
    let m = 10;
    for carrier in [0b1u64, 0b11, 0b1010_0110, 0b11_1111_1111] {
        let t = carrier.count_ones() as usize;
        let scores = tabulate(m, |s| f64::from(u8::from(s.bits() & carrier == carrier)));
        let tol = tolerance(m, 1.0);
        let phi = scores.shapley();
        let beta = scores.banzhaf();
        let matrix = scores.interaction_matrix();
        let inside = |i: usize| carrier >> i & 1 == 1;
        for i in 0..m {
            let (p, b) = if inside(i) {
                (1.0 / t as f64, 2f64.powi(1 - t as i32))
            } else {
                (0.0, 0.0)
            };
            assert_close(phi.values()[i], p, tol, "shapley");
            assert_close(beta.values()[i], b, tol, "banzhaf");
            for j in (0..m).filter(|&j| j != i) {
                let want = if inside(i) && inside(j) {
                    1.0 / (t - 1) as f64
                } else {
                    0.0
                };
                assert_close(matrix.get(i, j).unwrap(), want, tol, "matrix");
                assert_close(scores.interaction(i, j).unwrap(), want, tol, "pair");
            }
        }
    }
}

#[test]
fn complements_interact_positively_and_substitutes_negatively() {
    let m = 6;
    let tol = tolerance(m, 1.0);
    // Channels 1 and 4 only help together (like a position and its velocity).
    let both = tabulate(m, |s| f64::from(u8::from(s.contains(1) && s.contains(4))));
    assert_close(both.interaction(1, 4).unwrap(), 1.0, tol, "complements");
    // Channels 2 and 3 carry the same information: either one is enough.
    let either = tabulate(m, |s| f64::from(u8::from(s.contains(2) || s.contains(3))));
    assert_close(either.interaction(2, 3).unwrap(), -1.0, tol, "substitutes");
    assert_close(either.shapley().values()[2], 0.5, tol, "substitute's value");
    // Unrelated channels do not interact.
    assert_close(either.interaction(0, 5).unwrap(), 0.0, tol, "unrelated");
}

#[test]
fn twenty_players_keep_the_efficiency_residual_at_rounding_level() {
    let m = 20;
    let scores = tabulate(m, |s| {
        let x = s.bits() as f64;
        (x * 1e-3).sin() + 0.1 * s.len() as f64
    });
    let phi = scores.shapley();
    let spread = 2.0 + 0.1 * m as f64;
    assert!(phi.efficiency_residual().abs() <= tolerance(m, spread));
    let total: f64 = phi.values().iter().sum();
    let v = scores.scores();
    assert_close(
        total,
        v[v.len() - 1] - v[0],
        tolerance(m, spread),
        "efficiency",
    );
}

#[test]
fn scores_near_the_limits_of_f64_do_not_overflow() {
    let m = 8;
    // The range is 1.6e308, more than half of f64::MAX.
    let scores = tabulate(m, |s| -0.8e308 + 0.2e308 * s.len() as f64);
    for &phi in scores.shapley().values() {
        assert_close(phi, 0.2e308, 1e-12 * 0.2e308, "huge");
    }
    for &beta in scores.banzhaf().values() {
        assert_close(beta, 0.2e308, 1e-12 * 0.2e308, "huge banzhaf");
    }
    let tiny = tabulate(m, |s| 1e-310 * s.len() as f64);
    for &phi in tiny.shapley().values() {
        assert_close(phi, 1e-310, 1e-320, "tiny");
    }
}

#[test]
fn a_constant_game_pays_nobody() {
    let scores = tabulate(9, |_| 0.731);
    assert!(scores.shapley().values().iter().all(|&x| x == 0.0));
    assert!(scores.banzhaf().values().iter().all(|&x| x == 0.0));
    assert_eq!(scores.shapley().efficiency_residual(), 0.0);
}

#[test]
fn twenty_five_players_are_tabulated_and_valued() {
    // 2^25 scores: 256 MiB, the size the crate promises to handle.
    let m = 25;
    let worth: Vec<f64> = (0..m).map(|i| 1.0 / (i + 1) as f64).collect();
    let mut v = vec![0.0; 1 << m];
    for s in 1..v.len() {
        let lowest = s.trailing_zeros() as usize;
        v[s] = v[s & (s - 1)] + worth[lowest];
    }
    let scores = SubsetScores::new(names(m), v).unwrap();
    let tol = tolerance(m, worth.iter().sum());
    let phi = scores.shapley();
    for (i, &want) in worth.iter().enumerate() {
        assert_close(phi.values()[i], want, tol, "shapley");
    }
    assert!(phi.efficiency_residual().abs() <= tol);
    let beta = scores.banzhaf();
    for (i, &want) in worth.iter().enumerate() {
        assert_close(beta.values()[i], want, tol, "banzhaf");
    }
}
